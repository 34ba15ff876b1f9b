"""Test harness shared by every sdp_ros test that touches ROS: environment, node processes,
output collection, tiny synthetic scenes.

The pytest fixtures live in ``test/conftest.py`` and are thin wrappers around this module:

* ``ros_env`` (module scope): :func:`ros_environment` -- localhost discovery, a random
  ``ROS_DOMAIN_ID`` per test module (disjoint between pytest-xdist workers), the repo's Fast
  DDS profile, the colcon install (if any) on ``AMENT_PREFIX_PATH``. A session-wide default
  from the same function covers tests that start ROS without the fixture.
* ``ros_node``: an rclpy node in a private context (:class:`RosTestContext`).
* ``bag_dir(name)`` / ``real_stereo_bag``: committed or freshly generated bags.

Importing this module does not import rclpy; the classes that need it import it lazily.
"""
from __future__ import annotations

from collections.abc import Callable, Iterator
import contextlib
from dataclasses import dataclass, field
import os
from pathlib import Path
import random
import signal
import subprocess
import sys
import tempfile
import threading
import time
from typing import Any

import numpy as np

from sdp_ros.data.synth_common import SynthCamera, SynthFrame, SynthObject

REPO_ROOT = Path(__file__).resolve().parents[2]
FASTDDS_PROFILE = REPO_ROOT / 'config' / 'fastdds_localhost_shm.xml'
INSTALL_PREFIX = REPO_ROOT / 'install' / 'sdp_ros'
BAGS_DIR = REPO_ROOT / 'bags'


# --------------------------------------------------------------------------- environment


#: ``ROS_DOMAIN_ID`` values the tests draw from (Fast DDS's port formula allows up to 232).
TEST_DOMAIN_IDS = range(1, 101)


def worker_domain_ids() -> list[int]:
    """The :data:`TEST_DOMAIN_IDS` of this pytest-xdist worker: disjoint between workers.

    Worker ``gwK`` of ``N`` (``PYTEST_XDIST_WORKER`` / ``PYTEST_XDIST_WORKER_COUNT``) gets the
    ids ``d`` with ``d % N == K``, so two test modules running at the same time in different
    workers never share a DDS graph. Outside xdist: all of them.
    """
    worker = os.environ.get('PYTEST_XDIST_WORKER', '')
    count = int(os.environ.get('PYTEST_XDIST_WORKER_COUNT', '1') or '1')
    if not worker.startswith('gw') or count <= 1:
        return list(TEST_DOMAIN_IDS)
    k = int(worker[2:]) % count
    return [d for d in TEST_DOMAIN_IDS if d % count == k]


def ros_environment(domain_id: int | None = None) -> dict[str, str]:
    """Environment variables for an isolated local ROS 2 graph.

    ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``, ``ROS_DOMAIN_ID`` (random from
    :func:`worker_domain_ids` unless given), ``FASTRTPS_DEFAULT_PROFILES_FILE`` = the repo
    profile, ``AMENT_PREFIX_PATH`` with
    ``<repo>/install/sdp_ros`` prepended when it exists, ``PYTHONPATH`` with the repo root
    (so ``python -m sdp_ros...`` works from the source tree) and the install's
    ``site-packages`` (as sourcing ``install/setup.bash`` would), ``PYTHONUNBUFFERED=1``.
    """
    env: dict[str, str] = {
        'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST',
        'ROS_DOMAIN_ID': str(domain_id if domain_id is not None
                             else random.choice(worker_domain_ids())),
        'PYTHONUNBUFFERED': '1',
    }
    if FASTDDS_PROFILE.is_file():
        env['FASTRTPS_DEFAULT_PROFILES_FILE'] = str(FASTDDS_PROFILE)
    if INSTALL_PREFIX.is_dir():
        paths = [p for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
        if str(INSTALL_PREFIX) not in paths:
            paths.insert(0, str(INSTALL_PREFIX))
        env['AMENT_PREFIX_PATH'] = os.pathsep.join(paths)
    py = [p for p in os.environ.get('PYTHONPATH', '').split(os.pathsep) if p]
    if str(REPO_ROOT) not in py:
        py.insert(0, str(REPO_ROOT))
    site = install_site_packages()
    if site is not None and str(site) not in py:
        # what `source install/setup.bash` does (hook pythonpath.dsv): the colcon entry-point
        # scripts look up the sdp-ros distribution metadata there. `python -m` still imports
        # the source tree first (cwd), installed scripts the installed copy (as `ros2 run`).
        py.insert(0, str(site))
    env['PYTHONPATH'] = os.pathsep.join(py)
    return env


def install_site_packages() -> Path | None:
    """``<repo>/install/sdp_ros/lib/pythonX.Y/site-packages`` if the colcon install has it."""
    if not INSTALL_PREFIX.is_dir():
        return None
    exact = INSTALL_PREFIX / 'lib' / f'python{sys.version_info[0]}.{sys.version_info[1]}' / \
        'site-packages'
    if exact.is_dir():
        return exact
    found = sorted((INSTALL_PREFIX / 'lib').glob('python3*/site-packages'))
    return found[-1] if found else None


@contextlib.contextmanager
def patched_environ(values: dict[str, str]) -> Iterator[dict[str, str]]:
    """Set ``values`` in ``os.environ`` for the duration of the block, then restore."""
    old = {k: os.environ.get(k) for k in values}
    os.environ.update(values)
    try:
        yield values
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def resolve_executable(package: str, executable: str) -> Path:
    """Path of ``executable`` of ``package`` exactly as ``ros2 run`` finds it.

    ``ament_index_python.get_package_prefix(package) / 'lib' / package / executable``; raises
    ``FileNotFoundError`` if the package is unknown or the file is missing / not executable.
    """
    from ament_index_python.packages import PackageNotFoundError, get_package_prefix
    try:
        prefix = Path(get_package_prefix(package))
    except PackageNotFoundError:
        raise FileNotFoundError(
            f'package {package!r} not found on AMENT_PREFIX_PATH='
            f'{os.environ.get("AMENT_PREFIX_PATH", "")!r} (colcon build + source install?)'
        ) from None
    path = prefix / 'lib' / package / executable
    if not path.is_file():
        raise FileNotFoundError(f'{path} does not exist (no executable {executable!r} in '
                                f'package {package!r})')
    if not os.access(path, os.X_OK):
        raise FileNotFoundError(f'{path} is not executable')
    return path


# --------------------------------------------------------------------------- rclpy context


class RosTestContext:
    """A private rclpy context + node + executor for one test (call from the main thread).

    >>> with RosTestContext('probe') as rt:                   # doctest: +SKIP
    ...     rt.spin_until(lambda: done, timeout=5)
    """

    def __init__(self, node_name: str = 'sdp_test_probe') -> None:
        self.node_name = node_name
        self.context: Any = None
        self.node: Any = None
        self.executor: Any = None

    def __enter__(self) -> RosTestContext:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node(self.node_name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    def create_node(self, name: str) -> Any:
        """Another node in the same context (not added to the executor)."""
        import rclpy
        return rclpy.create_node(name, context=self.context)

    def spin_once(self, timeout: float = 0.05) -> None:
        self.executor.spin_once(timeout_sec=timeout)

    def spin_until(self, predicate: Callable[[], bool], timeout: float) -> bool:
        """Spin until ``predicate()`` is true (True) or ``timeout`` seconds passed (False)."""
        deadline = time.monotonic() + timeout
        while not predicate():
            if time.monotonic() > deadline:
                return False
            self.executor.spin_once(timeout_sec=0.02)
        return True

    def close(self) -> None:
        if self.context is None:
            return
        try:
            if self.executor is not None:
                self.executor.shutdown(timeout_sec=1.0)
            if self.node is not None:
                self.node.destroy_node()
        finally:
            if self.context.ok():
                self.context.shutdown()
            self.context = None


def wait_for_node(node: Any, name: str, timeout: float = 20.0, namespace: str | None = None,
                  poll: Callable[[], None] | None = None) -> bool:
    """Wait until a node called ``name`` (optionally in ``namespace``) is in the graph."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        for n, ns in node.get_node_names_and_namespaces():
            if n == name and (namespace is None or ns == namespace):
                return True
        if poll is not None:
            poll()
        time.sleep(0.05)
    return False


# --------------------------------------------------------------------------- node processes


def _node_name_from_args(args: list[str]) -> str | None:
    for i, a in enumerate(args):
        for prefix in ('__node:=', '__name:='):
            if a.startswith(prefix):
                return a[len(prefix):]
        if a in ('-r', '--remap') and i + 1 < len(args):
            for prefix in ('__node:=', '__name:='):
                if args[i + 1].startswith(prefix):
                    return args[i + 1][len(prefix):]
    return None


class NodeProcess:
    """Run a node as a subprocess for the duration of a ``with`` block.

    Parameters
    ----------
    exe_or_module : str
        ``'package/executable'`` (resolved with :func:`resolve_executable` and run with
        ``sys.executable`` so the venv and its library re-exec logic apply), a filesystem path
        to a script, or a dotted module (``'sdp_ros.nodes.passthrough_node'``, run with
        ``python -m``).
    args : list of str
        Arguments *after* ``--ros-args`` (e.g. ``['-r', '__node:=pt', '-p', 'x:=1']``); pass
        a list starting with ``'--ros-args'`` to control the whole tail yourself.
    env : dict, optional
        Extra environment on top of ``os.environ`` (which the ``ros_env`` fixture set up).
    node_name : str, optional
        Node name to wait for in the graph (default from ``__node:=`` in ``args``, else the
        module / executable basename). ``None`` and ``wait=False`` skip the wait.
    graph_node : rclpy Node, optional
        Node used to query the graph; default: a private context is created for the wait.
    ready_timeout : float
        Seconds to wait for the node to appear (``RuntimeError`` with the log tail if not).
    log_path : path, optional
        File receiving stdout+stderr (default a temp file); see :meth:`output`.
    wait : bool
        Wait for the node to appear in the graph in ``__enter__`` / :meth:`start`.
    namespace : str, optional
        Namespace the awaited node must have (default any).
    cli_args : list of str, optional
        Plain command-line arguments placed *before* ``--ros-args`` (e.g. a bag path).
    """

    def __init__(self, exe_or_module: str, args: list[str] | None = None,
                 env: dict[str, str] | None = None, node_name: str | None = None,
                 graph_node: Any = None, ready_timeout: float = 20.0,
                 log_path: str | Path | None = None, wait: bool = True,
                 namespace: str | None = None, cli_args: list[str] | None = None) -> None:
        self.target = exe_or_module
        self.args = list(args or [])
        self.cli_args = list(cli_args or [])
        self.extra_env = dict(env or {})
        self.graph_node = graph_node
        self.ready_timeout = ready_timeout
        self.wait = wait
        self.namespace = namespace
        self.node_name = node_name or _node_name_from_args(self.args) or \
            exe_or_module.replace('\\', '/').split('/')[-1].split('.')[-1].removesuffix('.py')
        if log_path is None:
            fd, name = tempfile.mkstemp(prefix='sdp_node_', suffix='.log')
            os.close(fd)
            log_path = name
        self.log_path = Path(log_path)
        self.proc: subprocess.Popen[bytes] | None = None
        self.returncode: int | None = None

    def command(self) -> list[str]:
        tail = self.args if self.args[:1] == ['--ros-args'] else (
            ['--ros-args'] + self.args if self.args else [])
        tail = self.cli_args + tail
        t = self.target
        if os.sep in t and Path(t).exists():
            return [sys.executable, str(Path(t))] + tail
        if '/' in t:
            package, exe = t.split('/', 1)
            return [sys.executable, str(resolve_executable(package, exe))] + tail
        return [sys.executable, '-m', t] + tail

    def __enter__(self) -> NodeProcess:
        self.start()
        return self

    def __exit__(self, *exc: Any) -> None:
        self.stop()

    def start(self) -> None:
        env = dict(os.environ)
        env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
        env['PYTHONUNBUFFERED'] = '1'
        py = [p for p in env.get('PYTHONPATH', '').split(os.pathsep) if p]
        if str(REPO_ROOT) not in py:
            env['PYTHONPATH'] = os.pathsep.join([str(REPO_ROOT)] + py)
        env.update(self.extra_env)
        cmd = self.command()
        self._log = self.log_path.open('wb')
        self.proc = subprocess.Popen(cmd, stdout=self._log, stderr=subprocess.STDOUT, env=env,
                                     cwd=str(REPO_ROOT))
        if not self.wait:
            return
        ok = self._wait_ready()
        if not ok:
            self.stop()
            raise RuntimeError(
                f'node {self.node_name!r} did not appear within {self.ready_timeout:.0f} s '
                f'(cmd {cmd}, exit code {self.returncode}); log:\n{self.output()[-4000:]}')

    def _wait_ready(self) -> bool:
        assert self.proc is not None

        def alive() -> None:
            if self.proc is not None and self.proc.poll() is not None:
                raise _Exited()
        try:
            if self.graph_node is not None:
                return wait_for_node(self.graph_node, self.node_name, self.ready_timeout,
                                     self.namespace, poll=alive)
            with RosTestContext('sdp_test_graph_probe') as rt:
                return wait_for_node(rt.node, self.node_name, self.ready_timeout,
                                     self.namespace, poll=alive)
        except _Exited:
            return False

    def running(self) -> bool:
        return self.proc is not None and self.proc.poll() is None

    def stop(self, timeout: float = 5.0) -> int | None:
        """SIGINT, wait ``timeout`` s, then SIGKILL. Returns the exit code."""
        if self.proc is None:
            return self.returncode
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(timeout=5.0)
        self.returncode = self.proc.returncode
        self.proc = None
        self._log.close()
        return self.returncode

    def output(self) -> str:
        """Everything the process wrote to stdout/stderr so far."""
        try:
            return self.log_path.read_text(encoding='utf-8', errors='replace')
        except FileNotFoundError:
            return ''


class _Exited(Exception):
    pass


# --------------------------------------------------------------------------- output collection


@dataclass
class Received:
    """One message received by :class:`OutputCollector`."""

    topic: str
    msg: Any
    recv_time: float  # time.monotonic()


class OutputCollector:
    """Subscribe to ``topics`` and keep every message with its receive time.

    Parameters
    ----------
    node : rclpy Node
        Node to create the subscriptions on; it must be spun (``RosTestContext`` does it in
        :meth:`wait_for`, or pass ``spin`` = a callable doing one spin step).
    topics : dict
        Topic name -> rclpy message class.
    qos : QoSProfile or int, optional
        Default: RELIABLE, KEEP_LAST(1000), VOLATILE. A reliable subscription matches only
        reliable publishers; pass ``rclpy.qos.qos_profile_sensor_data`` for best-effort ones.
    """

    def __init__(self, node: Any, topics: dict[str, Any], qos: Any = None,
                 spin: Callable[[], None] | None = None) -> None:
        from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
        if qos is None:
            qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                             reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.VOLATILE)
        self.node = node
        self.received: list[Received] = []
        self.by_topic: dict[str, list[Received]] = {t: [] for t in topics}
        self._lock = threading.Lock()
        self._spin = spin
        self._subs = [node.create_subscription(cls, topic, self._callback(topic), qos)
                      for topic, cls in topics.items()]

    def _callback(self, topic: str) -> Callable[[Any], None]:
        def cb(msg: Any) -> None:
            rec = Received(topic, msg, time.monotonic())
            with self._lock:
                self.received.append(rec)
                self.by_topic[topic].append(rec)
        return cb

    def messages(self, topic: str) -> list[Any]:
        with self._lock:
            return [r.msg for r in self.by_topic[topic]]

    def count(self, topic: str | None = None) -> int:
        with self._lock:
            return len(self.received) if topic is None else len(self.by_topic[topic])

    def wait_for(self, condition: int | dict[str, int] | Callable[[OutputCollector], bool],
                 timeout: float = 10.0, executor: Any = None) -> bool:
        """Spin until ``condition`` holds; True on success, False on timeout.

        ``condition``: total message count, ``{topic: count}``, or ``predicate(collector)``.
        Spins with ``executor.spin_once`` if given, else the ``spin`` callable from the
        constructor, else ``rclpy.spin_once(node)``.
        """
        pred: Callable[[OutputCollector], bool]
        if isinstance(condition, int):
            n = condition
            pred = lambda c: c.count() >= n  # noqa: E731
        elif isinstance(condition, dict):
            want = dict(condition)
            pred = lambda c: all(c.count(t) >= k for t, k in want.items())  # noqa: E731
        else:
            pred = condition
        deadline = time.monotonic() + timeout
        while not pred(self):
            if time.monotonic() > deadline:
                return False
            if executor is not None:
                executor.spin_once(timeout_sec=0.02)
            elif self._spin is not None:
                self._spin()
            else:
                import rclpy
                rclpy.spin_once(self.node, timeout_sec=0.02)
        return True

    def wait_for_publishers(self, timeout: float = 10.0, executor: Any = None) -> bool:
        """Wait until every subscribed topic has at least one publisher."""
        deadline = time.monotonic() + timeout
        while any(s.get_publisher_count() < 1 for s in self._subs):
            if time.monotonic() > deadline:
                return False
            if executor is not None:
                executor.spin_once(timeout_sec=0.02)
            else:
                time.sleep(0.02)
        return True

    def destroy(self) -> None:
        for s in self._subs:
            self.node.destroy_subscription(s)
        self._subs = []


# --------------------------------------------------------------------------- live-node helpers


def stamp_of(msg: Any) -> int:
    """``msg.header.stamp`` in integer nanoseconds."""
    return int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)


def call_service(rt: RosTestContext, srv_type: Any, name: str, request: Any,
                 timeout: float = 10.0) -> Any:
    """Call service ``name`` from ``rt``'s node and return the response (asserts it comes)."""
    cli = rt.node.create_client(srv_type, name)
    try:
        assert cli.wait_for_service(timeout_sec=timeout), f'service {name} not available'
        fut = cli.call_async(request)
        assert rt.spin_until(fut.done, timeout=timeout), f'no response from {name}'
        return fut.result()
    finally:
        rt.node.destroy_client(cli)


def set_parameters(rt: RosTestContext, node_fqn: str, values: dict[str, Any],
                   timeout: float = 10.0) -> list[Any]:
    """Set ``values`` on the running node ``node_fqn`` (one SetParameters call).

    Returns the rcl_interfaces/SetParametersResult of each parameter, in ``values`` order.
    """
    from rcl_interfaces.srv import SetParameters
    from rclpy.parameter import Parameter
    req = SetParameters.Request(
        parameters=[Parameter(k, value=v).to_parameter_msg() for k, v in values.items()])
    return list(call_service(rt, SetParameters, f'{node_fqn}/set_parameters', req,
                             timeout).results)


def get_parameters(rt: RosTestContext, node_fqn: str, names: list[str],
                   timeout: float = 10.0) -> list[Any]:
    """Current values (as Python objects) of parameters ``names`` of the node ``node_fqn``."""
    from rcl_interfaces.srv import GetParameters
    from rclpy.parameter import parameter_value_to_python
    res = call_service(rt, GetParameters, f'{node_fqn}/get_parameters',
                       GetParameters.Request(names=list(names)), timeout)
    return [parameter_value_to_python(v) for v in res.values]


def replay_into_node(rt: RosTestContext, bag: str | Path, outputs: dict[str, Any],
                     in_topics: dict[str, str], rate: float = 1.0,
                     settle_s: float = 0.5) -> tuple[OutputCollector, int]:
    """Subscribe the node's ``outputs`` ({topic: type}), replay ``bag``'s ``in_topics``.

    Waits for the node's publishers (and ``settle_s`` for its graph to see the subscriptions)
    before replaying at ``rate``; asserts the replay found subscribers. Returns the collector
    (still collecting; wait on it for the outputs) and the number of colour frames published.
    """
    from sdp_ros.tools.replay import replay_bag
    col = OutputCollector(rt.node, outputs, spin=rt.spin_once)
    assert col.wait_for_publishers(timeout=10.0, executor=rt.executor)
    time.sleep(settle_s)  # let the node's graph see the (new) subscriptions
    stats = replay_bag(rt.node, bag, rate=rate, topics=list(in_topics.values()))
    assert stats.subscribers_ready
    return col, int(stats.published[in_topics['color/image']])


class InputTap:
    """Subscriptions beside a node's to the colour and depth (or disparity) inputs of a
    ``style`` camera: what the node received, decoded as the node decodes it, by stamp (to run
    the core on the same input), and re-sent with later stamps (to observe a runtime parameter
    change on frames the node has seen before: its synchronizer refuses older stamps)."""

    def __init__(self, rt: RosTestContext, style: str) -> None:
        from sensor_msgs.msg import Image
        from stereo_msgs.msg import DisparityImage

        from sdp_ros.messages import topics
        self.rt = rt
        in_topics = topics.STYLE_TOPICS[style]
        self.color_topic = in_topics['color/image']
        self.disparity = 'depth/image' not in in_topics
        self.topic = in_topics['disparity'] if self.disparity else in_topics['depth/image']
        self.depth_type = DisparityImage if self.disparity else Image
        self.collector = OutputCollector(
            rt.node, {self.color_topic: Image, self.topic: self.depth_type}, spin=rt.spin_once)
        self._pubs: tuple[Any, Any] | None = None

    def wait_node_subscribed(self, timeout: float = 10.0) -> bool:
        """Wait until the node subscribes both inputs (this tap must not stand in for it)."""
        node = self.rt.node
        return self.rt.spin_until(lambda: node.count_subscribers(self.color_topic) >= 2
                                  and node.count_subscribers(self.topic) >= 2, timeout)

    def wait(self, n: int, timeout: float = 5.0) -> bool:
        """Wait until ``n`` frames (both inputs) were received here."""
        return self.collector.wait_for({self.color_topic: n, self.topic: n}, timeout=timeout)

    def depth_by_stamp(self) -> dict[int, np.ndarray]:
        """``{stamp: depth (m, NaN invalid)}`` of the depth messages received so far."""
        from sdp_ros.messages import image_io
        conv = image_io.disparity_to_depth_m if self.disparity else image_io.image_to_depth_m
        return {stamp_of(m): conv(m) for m in self.collector.messages(self.topic)}

    def color_by_stamp(self) -> dict[int, np.ndarray]:
        """``{stamp: BGR image}`` of the colour messages received so far."""
        from sdp_ros.messages import image_io
        return {stamp_of(m): image_io.image_to_bgr(m)
                for m in self.collector.messages(self.color_topic)}

    def resend(self, stamp: int, new_stamp: int, timeout: float = 5.0) -> None:
        """Publish the received frame ``stamp`` again (both inputs), stamped ``new_stamp``;
        returns once this tap has received the copies too (so the ``*_by_stamp`` maps have
        them)."""
        import copy
        sec, nsec = divmod(int(new_stamp), 1_000_000_000)
        msgs = []
        for topic in (self.color_topic, self.topic):
            msg = copy.deepcopy(next(m for m in self.collector.messages(topic)
                                     if stamp_of(m) == stamp))
            for h in [msg.header] + ([msg.image.header] if hasattr(msg, 'image') else []):
                h.stamp.sec, h.stamp.nanosec = sec, nsec
            msgs.append(msg)
        self.publish(msgs[0], msgs[1], timeout)

    def publish(self, color: Any, depth: Any, timeout: float = 5.0) -> None:
        """Publish a colour and a depth (or disparity) message of one stamp to the node's
        inputs; returns once this tap has received both."""
        from rclpy.qos import QoSProfile
        if self._pubs is None:
            from sensor_msgs.msg import Image
            node, qos = self.rt.node, QoSProfile(depth=5)  # reliable: matches every reader
            pubs = (node.create_publisher(Image, self.color_topic, qos),
                    node.create_publisher(self.depth_type, self.topic, qos))
            self.rt.spin_until(lambda: all(p.get_subscription_count() >= 2 for p in pubs),
                               timeout=10.0)
            self.rt.spin_until(lambda: False, timeout=0.5)  # the node's side of the match
            self._pubs = pubs
        stamp = stamp_of(color)
        self._pubs[0].publish(color)
        self._pubs[1].publish(depth)
        assert self.collector.wait_for(
            lambda c: all(any(stamp_of(m) == stamp for m in c.messages(t))
                          for t in (self.color_topic, self.topic)), timeout=timeout)

    def destroy(self) -> None:
        """Stop listening (keeps what was received)."""
        self.collector.destroy()


def stats_from_log(log: str, node_name: str) -> dict[str, int]:
    """The last ``<node_name> stats: key=value ...`` line a node logged on shutdown."""
    import re
    m = re.findall(rf'{re.escape(node_name)} stats: (.*)', log)
    assert m, log[-3000:]
    return {k: int(v) for k, v in (kv.split('=') for kv in m[-1].split())}


# --------------------------------------------------------------------------- frame accounting

#: Frames best-effort DDS may lose per input stream before a node on a loaded machine. They never
#: reach the node, so it cannot count them; everything that does reach it is counted.
MAX_DDS_LOST = 1
#: An RGB-D node's counters (:class:`sdp_ros.nodes.rgbd_base.RgbdNodeBase`) for a synchronized
#: pair that was not processed: replaced in the one-slot mailbox by a newer pair, refused while
#: converting, or failed in ``process()``.
PAIR_DROPS = ('dropped_stale', 'dropped_frame_id_mismatch', 'dropped_bad_input',
              'dropped_size_mismatch', 'dropped_processing_error')


def pairs_handled(counters: dict[str, int]) -> int:
    """``processed`` + every :data:`PAIR_DROPS` counter: the pairs the node is done with."""
    return counters.get('processed', 0) + sum(counters.get(k, 0) for k in PAIR_DROPS)


def accounting_problems(counters: dict[str, int], sent: int,
                        max_lost: int = MAX_DDS_LOST) -> list[str]:
    """What is wrong with an RGB-D node's counters after ``sent`` colour + depth frames.

    Exact for what reached the node: every frame received on both inputs is paired (a bag
    replay sends both streams of every frame), and every pair is processed or dropped under
    one of :data:`PAIR_DROPS` -- ``processed + dropped_stale (+ the other drops) == pairs``.
    Best-effort DDS may lose up to ``max_lost`` frames per input before the node (outside the
    node); those can only remove pairs. Empty list: all accounted for.
    """
    problems = []
    got = (counters.get('received_color', 0), counters.get('received_depth', 0))
    lost = [sent - g for g in got]
    if not all(0 <= n <= max_lost for n in lost):
        problems.append(f'received colour/depth {got} of {sent} sent (at most {max_lost} lost)')
    pairs = counters.get('pairs', 0)
    if not sent - sum(lost) <= pairs <= sent - max(lost):
        problems.append(f'{pairs} pairs from {got} received frames')
    if pairs_handled(counters) != pairs:
        problems.append(f'processed + drops = {pairs_handled(counters)} != {pairs} pairs')
    return problems


#: Node arguments for a /diagnostics status every 0.25 s (the default is 1 s):
#: :meth:`NodeDiagnostics.wait_accounted` waits for two statuses made after it is called.
FAST_DIAGNOSTICS = ['-p', 'diagnostics_period_s:=0.25']


class NodeDiagnostics:
    """The ``/diagnostics`` statuses of one node (``hardware_id`` = its fully qualified name).

    Subscribes on ``rt``'s node when created; keep it for the whole test (several node
    processes of the same name: call :meth:`new_process` between them).
    """

    def __init__(self, rt: RosTestContext, node_fqn: str) -> None:
        from diagnostic_msgs.msg import DiagnosticArray
        self.rt = rt
        self.node_fqn = node_fqn
        self.collector = OutputCollector(rt.node, {'/diagnostics': DiagnosticArray},
                                         spin=rt.spin_once)
        self._mark = 0

    def new_process(self) -> None:
        """Forget the statuses of a previous node process (same node name)."""
        self._mark = self.collector.count()

    def statuses(self, since: float | None = None) -> list[tuple[float, dict[str, str]]]:
        """``(stamp, {key: value})`` of this process's statuses, oldest first; ``stamp`` is
        the header stamp (the node's wall clock when it made the status, s). ``since``: only
        those made at or after this ``time.time()``."""
        out = []
        for rec in self.collector.by_topic['/diagnostics'][self._mark:]:
            made = rec.msg.header.stamp.sec + rec.msg.header.stamp.nanosec * 1e-9
            if since is not None and made < since:
                continue
            for st in rec.msg.status:
                if st.hardware_id == self.node_fqn:
                    out.append((made, {kv.key: kv.value for kv in st.values}))
        return out

    def counters(self, back: int = 1, since: float | None = None) -> dict[str, int]:
        """The integer values of the newest status (``back=2``: the one before; {} if none)."""
        st = self.statuses(since)
        if len(st) < back:
            return {}
        return {k: int(v) for k, v in st[-back][1].items() if v.lstrip('-').isdigit()}

    def wait_accounted(self, sent: int, timeout: float = 15.0,
                       max_lost: int = MAX_DDS_LOST) -> dict[str, int]:
        """Wait until the counters account for ``sent`` frames (:func:`accounting_problems`,
        asserted), in two consecutive statuses the node made after this call (a status made
        earlier, or delivered late by a starved executor, may predate the last frame), then
        return them. Call it once the outputs of the last frame have arrived."""
        keys = ('received_color', 'received_depth', 'pairs', 'processed', *PAIR_DROPS)
        t0 = time.time()

        def settled(_: Any) -> bool:
            c, before = self.counters(since=t0), self.counters(2, since=t0)
            return bool(before) and not accounting_problems(c, sent, max_lost) and \
                all(c.get(k, 0) == before.get(k, 0) for k in keys)
        self.collector.wait_for(settled, timeout=timeout)
        c = self.counters(since=t0)
        problems = accounting_problems(c, sent, max_lost)
        assert not problems, (problems, sent, c)
        return c

    def destroy(self) -> None:
        self.collector.destroy()


#: Key of every ``config/*.yaml``: all node names, so a renamed node still gets its values.
PARAM_FILE_KEY = '/**'


# --------------------------------------------------------------------------- tiny scenes


@dataclass
class _Blob:
    instance_id: int
    category: str
    x: float
    y: float
    w: float
    h: float
    z: float
    vx: float
    color: tuple[int, int, int] = field(default=(0, 0, 255))


def tiny_scene(n_frames: int = 4, seed: int = 0, width: int = 64, height: int = 48,
               fps: float = 15.0, start_ns: int = 1_000_000_000, style: str = 'zed',
               frame_id: str = 'tiny_optical') -> tuple[SynthCamera, Iterator[SynthFrame]]:
    """Deterministic toy RGB-D sequence: a grey floor/wall with two moving coloured boxes.

    For harness/bag tests only (fast, any size). ``style='zed'`` fills ``depth_m`` (NaN in a
    corner), ``'bumblebee'`` fills ``disparity_px`` (0.0 holes) and ``salient_mask``.
    """
    rng = np.random.default_rng(seed)
    f = 0.9 * width
    cam = SynthCamera(f, f, (width - 1) / 2, (height - 1) / 2, width, height, frame_id, 0.12)
    blobs = [
        _Blob(1, 'person', width * 0.1, height * 0.2, width * 0.2, height * 0.6, 2.0,
              width * 0.02, (40, 60, 200)),
        _Blob(2, 'box', width * 0.6, height * 0.5, width * 0.25, height * 0.3, 1.2,
              -width * 0.01, (200, 120, 30)),
    ]
    period = int(round(1e9 / fps))
    base_noise = rng.integers(0, 12, size=(height, width, 3), dtype=np.uint8)

    def gen() -> Iterator[SynthFrame]:
        for i in range(n_frames):
            color = np.full((height, width, 3), 110, dtype=np.uint8) + base_noise
            depth = np.full((height, width), 4.0, dtype=np.float32)
            inst = np.zeros((height, width), dtype=np.uint16)
            objects = []
            for b in sorted(blobs, key=lambda b: -b.z):
                x0 = int(round(b.x + b.vx * i))
                y0 = int(round(b.y))
                x1, y1 = min(width, x0 + int(b.w)), min(height, y0 + int(b.h))
                x0c, y0c = max(0, x0), max(0, y0)
                if x1 <= x0c or y1 <= y0c:
                    continue
                color[y0c:y1, x0c:x1] = b.color
                depth[y0c:y1, x0c:x1] = b.z
                inst[y0c:y1, x0c:x1] = b.instance_id
                objects.append((b, (x0c, y0c, x1 - x0c, y1 - y0c)))
            out_objs = []
            for b, box in objects:
                total = max(1, box[2] * box[3])
                vis = float((inst == b.instance_id).sum()) / total
                out_objs.append(SynthObject(b.instance_id, b.category, box, b.z, vis,
                                            salient=b.category == 'box'))
            depth[:2, :2] = np.nan
            stamp = start_ns + i * period
            if style == 'zed':
                yield SynthFrame(stamp, color, depth, None, inst, None, out_objs,
                                 {'index': i, 'scene': 'tiny'})
            else:
                disp = np.where(np.isfinite(depth), f * 0.12 / depth, 0.0).astype(np.float32)
                sal = inst == 2
                yield SynthFrame(stamp, color, None, disp, inst, sal, out_objs,
                                 {'index': i, 'sequence': 'tiny'})
    return cam, gen()


def make_tiny_bag(path: str | Path, style: str = 'zed', n_frames: int = 4, width: int = 64,
                  height: int = 48, seed: int = 0, fps: float = 15.0,
                  start_ns: int = 1_000_000_000) -> Path:
    """Write :func:`tiny_scene` as a ``style`` bag at ``path`` (see
    :mod:`sdp_ros.data.sequence_writer`)."""
    from sdp_ros.data.sequence_writer import write_sequence
    cam, frames = tiny_scene(n_frames, seed, width, height, fps, start_ns, style)
    return write_sequence(path, style, cam, frames, n_frames=n_frames, source='tiny_scene',
                          progress=False)


def synth_available(module: str) -> bool:
    """True if ``sdp_ros.data.<module>`` can be imported (module or package)."""
    import importlib.util

    return importlib.util.find_spec(f'sdp_ros.data.{module}') is not None


# --------------------------------------------------------------------------- image encodings

#: The raw ``sensor_msgs/Image`` encodings the converters must handle, written down from
#: ``sensor_msgs/image_encodings.hpp`` independently of ``image_io.ENCODINGS`` (so a test that
#: compares the two notices an encoding dropped from the converter): name -> (numpy dtype of
#: one channel, channels, how ``image_to_bgr`` / ``image_to_depth_m`` read it). Kinds: ``bgr``,
#: ``rgb``, ``bgra``, ``rgba`` (channel orders), ``mono`` (grey), ``mono16`` (grey, and depth
#: in mm), ``bayer_<pattern>`` (mosaic named from the top-left 2x2 block), ``depth_mm``,
#: ``depth_m``. The OpenCV-style names ``8UC3`` / ``8UC4`` are read as BGR / BGRA (cv_bridge).
RAW_ENCODINGS: dict[str, tuple[str, int, str]] = {
    'rgb8': ('u1', 3, 'rgb'),
    'bgr8': ('u1', 3, 'bgr'),
    'rgba8': ('u1', 4, 'rgba'),
    'bgra8': ('u1', 4, 'bgra'),
    'mono8': ('u1', 1, 'mono'),
    'mono16': ('u2', 1, 'mono16'),
    'bayer_rggb8': ('u1', 1, 'bayer_rggb'),
    'bayer_bggr8': ('u1', 1, 'bayer_bggr'),
    'bayer_gbrg8': ('u1', 1, 'bayer_gbrg'),
    'bayer_grbg8': ('u1', 1, 'bayer_grbg'),
    '8UC1': ('u1', 1, 'mono'),
    '8UC3': ('u1', 3, 'bgr'),
    '8UC4': ('u1', 4, 'bgra'),
    '16UC1': ('u2', 1, 'depth_mm'),
    '32FC1': ('f4', 1, 'depth_m'),
}
