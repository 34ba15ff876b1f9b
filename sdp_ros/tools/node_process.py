"""A ROS 2 node run as a subprocess for the duration of a ``with`` block.

:class:`NodeProcess` starts a package executable (resolved like ``ros2 run``), a script or a
``python -m`` module with ``--ros-args``, writes its output to a log file, waits until the
node appears in the graph (failing with the log tail if it exits or never appears), and stops
it with SIGINT, then SIGKILL. The soak, latency, benchmark and people-pipeline tools and the
live node tests all start nodes this way.
"""
from __future__ import annotations

import os
from pathlib import Path
import signal
import subprocess
import sys
import tempfile
from typing import Any

from sdp_ros.tools.ros_context import RosTestContext, wait_for_node
from sdp_ros.tools.ros_env import REPO_ROOT, resolve_executable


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
