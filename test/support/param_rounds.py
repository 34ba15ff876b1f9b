"""Runtime parameter rounds: one live node process, many (set, send a frame, compare) rounds.

A :class:`Row` names one writable parameter, the value it is set to and the other values set
with it (``context``: what makes the change visible on the test frame, e.g. ``ranking: R1``
for ``nms_iou``). :func:`run_rows` sets each row through the node's SetParameters service
(``ros2 param set``), resetting the previous row's values in the same call, sends one frame
and compares what the node published with the core run with the new values; it also checks,
in this process, that the new values change the core's result on that frame (else the row
would not notice a change that is accepted but never applied). :func:`coverage_problems`
makes a parameter the table forgot fail the test: the rows and the node-level checks must
cover exactly the node's writable parameters, and every read-only one is refused.
"""
from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
import time
from typing import Any

import numpy as np
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import CameraInfo, Image
from std_msgs.msg import Header

from sdp_ros.algorithms.params import ParamSpec
from sdp_ros.messages import image_io
from sdp_ros.tools.node_process import NodeProcess
from sdp_ros.tools.ros_context import OutputCollector, RosTestContext
from support.harness import get_parameters, set_parameters, stamp_of

SEC = 1_000_000_000

#: Publisher profiles of the inputs: what a camera driver uses (sensor data: best effort,
#: volatile) and what a bag player / our own tests use (reliable, volatile).
INPUT_QOS = {
    'sensor_data': QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=5,
                              reliability=ReliabilityPolicy.BEST_EFFORT,
                              durability=DurabilityPolicy.VOLATILE),
    'reliable': QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=50,
                           reliability=ReliabilityPolicy.RELIABLE,
                           durability=DurabilityPolicy.VOLATILE),
}


@dataclass(frozen=True)
class Row:
    """Set ``name`` to ``value`` (with ``context``) and compare one frame with the core."""

    name: str
    value: Any
    context: Mapping[str, Any] = field(default_factory=dict)


def writable(specs: Iterable[ParamSpec]) -> set[str]:
    return {s.name for s in specs if not s.read_only}


def read_only(specs: Iterable[ParamSpec]) -> set[str]:
    return {s.name for s in specs if s.read_only}


def coverage_problems(specs: Sequence[ParamSpec], rows: Iterable[Row],
                      node_checks: Iterable[str]) -> list[str]:
    """Writable parameters without a row or node-level check, and names checked that are not
    writable parameters of the node (a read-only one, a typo, a removed one)."""
    covered = {r.name for r in rows} | set(node_checks)
    want = writable(specs)
    problems = [f'{n}: writable parameter without a runtime check' for n in sorted(want - covered)]
    problems += [f'{n}: checked but not a writable parameter' for n in sorted(covered - want)]
    return problems


def other_value(spec: ParamSpec) -> Any:
    """A valid value different from the default (for the read-only refusal checks)."""
    d = spec.default
    if isinstance(d, bool):
        return not d
    if spec.choices:
        return next(c for c in spec.choices if c != d)
    if isinstance(d, str):
        return d + 'x'
    if spec.min is not None and spec.max is not None:
        v = type(d)(spec.max) if d != spec.max else type(d)(spec.min)
        return v
    return type(d)(d + 1)


def same(a: Any, b: Any, atol: float = 1e-6) -> bool:
    """Deep equality of nested lists / tuples / dicts of numbers, strings and arrays (NaN ==
    NaN; floats within ``atol``)."""
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(same(a[k], b[k], atol) for k in a)
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        a, b = np.asarray(a), np.asarray(b)
        if a.shape != b.shape:
            return False
        if a.dtype.kind in 'fc' or b.dtype.kind in 'fc':
            return bool(np.allclose(a, b, rtol=0.0, atol=atol, equal_nan=True))
        return bool(np.array_equal(a, b))
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return len(a) == len(b) and all(same(x, y, atol) for x, y in zip(a, b, strict=True))
    if isinstance(a, float) or isinstance(b, float):
        return isinstance(a, (int, float)) and isinstance(b, (int, float)) and \
            abs(float(a) - float(b)) <= atol
    return bool(a == b)


def header(stamp: int, frame_id: str = 'cam_optical') -> Header:
    h = Header(frame_id=frame_id)
    h.stamp.sec, h.stamp.nanosec = divmod(int(stamp), SEC)
    return h


#: An RGB-D node's inputs (relative to the namespace): type, and whether the node must
#: subscribe before frames are sent.
RGBD_INPUTS = {'color/image': (Image, True), 'depth/image': (Image, True),
               'color/camera_info': (CameraInfo, False)}


class LiveRounds:
    """One node process in namespace ``ns`` fed by this test's publishers of ``inputs``
    (:data:`RGBD_INPUTS` by default; profile ``qos``, or per input ``input_qos``), collecting
    ``outputs`` (relative names under the node)."""

    def __init__(self, rt: RosTestContext, node: str, ns: str, outputs: Mapping[str, Any],
                 params: Mapping[str, Any] | None = None, qos: str = 'reliable',
                 args: Sequence[str] = (), inputs: Mapping[str, tuple[Any, bool]] | None = None,
                 input_qos: Mapping[str, str] | None = None) -> None:
        self.rt, self.node, self.ns = rt, node, ns
        self.fqn = f'{ns}/{node}'
        self.topics = {rel: f'{self.fqn}/{rel}' for rel in outputs}
        self.collector = OutputCollector(
            rt.node, {f'{self.fqn}/{rel}': cls for rel, cls in outputs.items()},
            spin=rt.spin_once)
        from diagnostic_msgs.msg import DiagnosticArray
        self.diag = OutputCollector(rt.node, {'/diagnostics': DiagnosticArray},
                                    spin=rt.spin_once)
        self.inputs = dict(RGBD_INPUTS if inputs is None else inputs)
        self.pubs = {rel: rt.node.create_publisher(
            cls, f'{ns}/{rel}', INPUT_QOS[(input_qos or {}).get(rel, qos)])
            for rel, (cls, _) in self.inputs.items()}
        pargs = ['-r', f'__ns:={ns}', '-p', 'diagnostics_period_s:=0.1', *args]
        for k, v in (params or {}).items():
            pargs += ['-p', f'{k}:={v}']
        self.proc = NodeProcess(f'sdp_ros/{node}', args=pargs, namespace=ns, node_name=node,
                                graph_node=rt.node, ready_timeout=60.0)
        self.stamp = 1000 * SEC

    @property
    def pub_color(self) -> Any:
        return self.pubs['color/image']

    @property
    def pub_depth(self) -> Any:
        return self.pubs['depth/image']

    def __enter__(self) -> LiveRounds:
        self.proc.start()
        wanted = [self.pubs[rel] for rel, (_, must) in self.inputs.items() if must]
        try:
            assert self.rt.spin_until(
                lambda: all(p.get_subscription_count() >= 1 for p in wanted), 20.0), \
                f'node never subscribed:\n{self.log()}'
        except BaseException:
            self.proc.stop()  # __exit__ is not called when __enter__ fails
            raise
        self.rt.spin_until(lambda: False, timeout=0.3)  # the node's side of the match
        return self

    def __exit__(self, *exc: Any) -> None:
        self.proc.stop()

    def log(self) -> str:
        return self.proc.output()

    # ------------------------------------------------------------------ parameters
    def set(self, values: Mapping[str, Any]) -> list[Any]:
        return set_parameters(self.rt, self.fqn, dict(values))

    def set_ok(self, values: Mapping[str, Any]) -> None:
        res = self.set(values)
        bad = [(k, r.reason) for k, r in zip(values, res, strict=True) if not r.successful]
        assert not bad, f'update {dict(values)} refused: {bad}'

    def get(self, names: Sequence[str]) -> list[Any]:
        return get_parameters(self.rt, self.fqn, list(names))

    # ------------------------------------------------------------------ frames
    def send(self, bgr: np.ndarray, depth: Image | np.ndarray, stamp: int | None = None,
             color_frame: str = 'cam_optical', depth_frame: str = 'cam_optical',
             depth_stamp: int | None = None) -> int:
        """Publish one colour + depth pair (depth: metres array -> 32FC1, or a ready Image)."""
        if stamp is None:
            self.stamp += SEC // 10
            stamp = self.stamp
        self.stamp = max(self.stamp, stamp, depth_stamp or 0)
        dstamp = stamp if depth_stamp is None else depth_stamp
        if isinstance(depth, np.ndarray):
            dmsg = image_io.float32_to_image(depth.astype(np.float32), header(dstamp, depth_frame))
        else:
            dmsg = depth
            dmsg.header = header(dstamp, depth_frame)
        self.pub_depth.publish(dmsg)
        self.pub_color.publish(image_io.bgr_to_image(bgr, header(stamp, color_frame)))
        return stamp

    def outputs(self, rel: str, stamp: int) -> list[Any]:
        return [m for m in self.collector.messages(self.topics[rel]) if stamp_of(m) == stamp]

    def wait(self, stamp: int, want: Mapping[str, int], timeout: float = 30.0) -> bool:
        """Wait until ``want[rel]`` messages of ``stamp`` arrived on each output ``rel``."""
        return self.collector.wait_for(
            lambda c: all(len(self.outputs(r, stamp)) >= n for r, n in want.items()),
            timeout=timeout)

    def send_wait(self, bgr: np.ndarray, depth: Any, rels: Sequence[str]) -> int:
        """Send a pair and wait for one message of it on each output of ``rels``."""
        s = self.send(bgr, depth)
        assert self.wait(s, {r: 1 for r in rels}), self.log()[-3000:]
        return s

    def bgr(self, rel: str, stamp: int) -> np.ndarray:
        """The colour image output ``rel`` of ``stamp``."""
        return image_io.image_to_bgr(self.outputs(rel, stamp)[0])

    def warm_up(self, bgr: np.ndarray, depth: np.ndarray, rel: str,
                timeout: float = 60.0) -> None:
        """Send the frame until an output comes (DDS matching, first-frame costs)."""
        deadline = time.monotonic() + timeout
        while True:
            s = self.send(bgr, depth)
            if self.wait(s, {rel: 1}, timeout=3.0):
                return
            assert time.monotonic() < deadline, f'node never produced output:\n{self.log()}'

    def status_values(self) -> dict[str, str]:
        """Key/values of the node's newest /diagnostics status ({} if none yet)."""
        for m in reversed(self.diag.messages('/diagnostics')):
            for st in m.status:
                if st.hardware_id == self.fqn:
                    return {kv.key: kv.value for kv in st.values}
        return {}

    def wait_status(self, pred: Callable[[dict[str, str]], bool], timeout: float = 10.0
                    ) -> dict[str, str]:
        self.diag.wait_for(lambda c: pred(self.status_values()), timeout=timeout)
        return self.status_values()


def run_rows(rounds: Any, rows: Sequence[Row], baseline: Mapping[str, Any],
             expect: Callable[[dict[str, Any]], Any],
             observe: Callable[[dict[str, Any]], Any]) -> list[str]:
    """Run every row on the live node; the problems found (empty: all rows passed).

    ``expect(values)`` is the core's result with ``values`` (in this process);
    ``observe(values)`` sends the frame to the node and returns its output in the same form
    (``values`` tells it e.g. how many crops to wait for). Each row's update also puts the
    previous row's parameters back to ``baseline``.
    """
    problems: list[str] = []
    previous: set[str] = set()
    for row in rows:
        before = {**baseline, **row.context}
        values = {**before, row.name: row.value}
        want = expect(values)
        if same(want, expect(before)):
            problems.append(f'{row.name}={row.value!r} (context {dict(row.context)}) does not '
                            'change the core result on the test frame: pick another value')
        update = {k: baseline[k] for k in previous}
        update.update(row.context)
        update[row.name] = row.value
        rounds.set_ok(update)
        previous = set(row.context) | {row.name}
        got = observe(values)
        if not same(got, want):
            problems.append(f'{row.name}={row.value!r}: the node output is not the core '
                            'result with the new value')
    if previous:
        rounds.set_ok({k: baseline[k] for k in previous})
    return problems


def read_only_problems(rounds: Any, specs: Sequence[ParamSpec]) -> list[str]:
    """Every read-only parameter: a set to another valid value is refused and changes
    nothing."""
    problems = []
    for spec in specs:
        if not spec.read_only:
            continue
        before = rounds.get([spec.name])[0]
        res = rounds.set({spec.name: other_value(spec)})[0]
        after = rounds.get([spec.name])[0]
        if res.successful or after != before:
            problems.append(f'{spec.name}: read-only but the update was accepted '
                            f'({before!r} -> {after!r})')
    return problems


#: The writable parameters every RGB-D node has, checked by :func:`common_rgbd_problems`.
COMMON_RGBD_CHECKS = ('slop_s', 'require_same_frame_id', 'diagnostics_window_s')


def _only_colour(rounds: LiveRounds, bgr: np.ndarray, stamp: int) -> None:
    rounds.pub_color.publish(image_io.bgr_to_image(bgr, header(stamp)))


def common_rgbd_problems(rounds: LiveRounds, bgr: np.ndarray, depth: np.ndarray,
                         rel: str) -> list[str]:
    """``slop_s``, ``require_same_frame_id`` and ``diagnostics_window_s`` changed at runtime,
    each seen on both sides: the pair (or status) the new value gives and the old one does
    not. ``rel``: an output the node publishes for every processed frame."""
    problems = []

    def pair_out(slop: float, gap_ns: int) -> bool:
        """A colour and a depth ``gap_ns`` apart, then a lone colour 1 s later (which makes
        the synchronizer decide): was the pair processed?"""
        rounds.set_ok({'slop_s': slop})
        s = rounds.send(bgr, depth, depth_stamp=rounds.stamp + SEC // 10 + gap_ns)
        _only_colour(rounds, bgr, s + SEC)
        rounds.stamp = s + SEC
        return rounds.wait(s, {rel: 1}, timeout=5.0 if slop > 0.1 else 1.5)

    if not pair_out(0.3, SEC // 5):
        problems.append('slop_s=0.3: a colour/depth pair 0.2 s apart was not processed')
    if pair_out(0.05, SEC // 5):
        problems.append('slop_s=0.05: a colour/depth pair 0.2 s apart was processed')

    def frame_ids_out(require: bool) -> bool:
        rounds.set_ok({'require_same_frame_id': require})
        s = rounds.send(bgr, depth, color_frame='cam_a', depth_frame='cam_b')
        ok = rounds.wait(s, {rel: 1}, timeout=5.0 if not require else 1.5)
        return ok and rounds.outputs(rel, s)[0].header.frame_id == 'cam_a'

    if not frame_ids_out(False):
        problems.append('require_same_frame_id=false: a pair of frame_ids cam_a / cam_b was '
                        'dropped (or restamped)')
    if frame_ids_out(True):
        problems.append('require_same_frame_id=true: a pair of frame_ids cam_a / cam_b was '
                        'processed')

    for window in (2.5, 10.0):
        rounds.set_ok({'diagnostics_window_s': window})
        st = rounds.wait_status(lambda v, w=window: v.get('window_s') == f'{w:g}')
        if st.get('window_s') != f'{window:g}':
            problems.append(f'diagnostics_window_s={window}: status window_s is '
                            f'{st.get("window_s")}')
    return problems


def check_rgbd_node(rounds: LiveRounds, rows: Sequence[Row], baseline: Mapping[str, Any],
                    expect: Callable[[dict[str, Any]], Any],
                    observe: Callable[[dict[str, Any]], Any], specs: Sequence[ParamSpec],
                    bgr: np.ndarray, depth: np.ndarray, rel: str) -> None:
    """An RGB-D node's whole table (:func:`run_rows`, :func:`common_rgbd_problems`,
    :func:`read_only_problems`); asserts that it found no problem (listing all of them)."""
    problems = (run_rows(rounds, rows, baseline, expect, observe)
                + common_rgbd_problems(rounds, bgr, depth, rel)
                + read_only_problems(rounds, specs))
    assert not problems, problems
