"""launch/*.launch.py, checked without ``launch`` (not installable from PyPI), and parameter
files that reach renamed nodes.

The launch files run against a small model of the documented Jazzy ``launch`` / ``launch_ros``
API (keyword-only signatures as documented, so a misspelt or unknown argument raises
TypeError): ``LaunchDescription(initial_entities)``, ``DeclareLaunchArgument(name, *,
default_value, description, choices)``, ``OpaqueFunction(*, function, args, kwargs)`` and
``Node(*, executable, package, name, namespace, parameters, remappings, output, ...)``. For every
camera preset and detector input, each ``Node`` the launch file returns is checked: the
executable is an sdp_ros node, its parameter file is installed and keyed ``/**``, and the node,
started in this process with exactly that name, namespace, parameter file, parameters and
remaps, subscribes to every remapped topic (so every remap names a declared input) and to no
input left unconnected.
"""
from __future__ import annotations

from collections.abc import Iterator
import importlib.util
import inspect
from pathlib import Path
import sys
import types
from typing import Any

import pytest
import yaml

from sdp_ros import entry_points
from sdp_ros.messages.topics import CAMERA_PRESETS
from sdp_ros.tools import launch_support
from sdp_ros.tools.param_docs import PARAM_FILE_KEY

REPO = Path(__file__).resolve().parents[2]
LAUNCH_FILES = sorted((REPO / 'launch').glob('*.launch.py'))

pytestmark = pytest.mark.timeout(120)


# --------------------------------------------------------------------------- launch API model
class LaunchDescription:
    def __init__(self, initial_entities: list[Any] | None = None, *,
                 deprecated_reason: str | None = None) -> None:
        self.entities = list(initial_entities or [])


class DeclareLaunchArgument:
    def __init__(self, name: str, *, default_value: Any = None, description: str | None = None,
                 choices: list[str] | None = None) -> None:
        assert isinstance(name, str) and (choices is None or isinstance(choices, list))
        if choices is not None and default_value is not None:
            assert default_value in choices, (name, default_value, choices)
        self.name, self.default_value, self.description, self.choices = (
            name, default_value, description, choices)


class OpaqueFunction:
    def __init__(self, *, function: Any, args: list[Any] | None = None,
                 kwargs: dict[str, Any] | None = None) -> None:
        assert callable(function)
        self.function, self.args, self.kwargs = function, args or [], kwargs or {}

    def execute(self, context: Any) -> list[Any]:
        return self.function(context, *self.args, **self.kwargs)


class Node:
    def __init__(self, *, executable: str, package: str | None = None, name: str | None = None,
                 namespace: str | None = None, exec_name: str | None = None,
                 parameters: list[Any] | None = None,
                 remappings: list[tuple[str, str]] | None = None,
                 ros_arguments: list[str] | None = None, arguments: list[str] | None = None,
                 output: str = 'log') -> None:
        self.executable, self.package, self.name, self.namespace = (
            executable, package, name, namespace)
        self.parameters = list(parameters or [])
        self.remappings = list(remappings or [])
        self.arguments = list(arguments or [])
        self.output = output


@pytest.fixture
def launch_api(monkeypatch: pytest.MonkeyPatch) -> Iterator[None]:
    mods = {name: types.ModuleType(name)
            for name in ('launch', 'launch.actions', 'launch_ros', 'launch_ros.actions')}
    mods['launch'].LaunchDescription = LaunchDescription  # type: ignore[attr-defined]
    mods['launch.actions'].DeclareLaunchArgument = DeclareLaunchArgument  # type: ignore
    mods['launch.actions'].OpaqueFunction = OpaqueFunction  # type: ignore[attr-defined]
    mods['launch_ros.actions'].Node = Node  # type: ignore[attr-defined]
    for name, mod in mods.items():
        monkeypatch.setitem(sys.modules, name, mod)
    yield


def _load(path: Path) -> Any:
    spec = importlib.util.spec_from_file_location(f'launch_file_{path.stem}', path)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _launch(path: Path, values: dict[str, str]) -> tuple[list[DeclareLaunchArgument], list[Node]]:
    desc = _load(path).generate_launch_description()
    assert isinstance(desc, LaunchDescription)
    args = [e for e in desc.entities if isinstance(e, DeclareLaunchArgument)]
    funcs = [e for e in desc.entities if isinstance(e, OpaqueFunction)]
    assert len(args) + len(funcs) == len(desc.entities) and len(funcs) == 1
    config = {a.name: a.default_value for a in args}
    config.update(values)
    context = types.SimpleNamespace(launch_configurations=config)
    nodes = funcs[0].execute(context)
    assert all(isinstance(n, Node) for n in nodes)
    return args, nodes


def _node_classes() -> dict[str, Any]:
    out = {}
    for exe, target in entry_points.NODES.items():
        module = importlib.import_module(target.split(':')[0])
        classes = [c for _, c in inspect.getmembers(module, inspect.isclass)
                   if c.__module__ == module.__name__ and hasattr(c, 'topic_names')]
        if classes:
            out[exe] = classes[0]
    return out


def _cli_args(node: Node) -> list[str]:
    args = ['--ros-args', '-r', f'__ns:={node.namespace}', '-r', f'__node:={node.name}']
    for p in node.parameters:
        if isinstance(p, dict):
            for k, v in p.items():
                args += ['-p', f'{k}:={v}']
        else:
            args += ['--params-file', str(p)]
    for src, dst in node.remappings:
        args += ['-r', f'{src}:={dst}']
    return args


def test_every_launch_file_declares_the_camera_arguments(launch_api: None) -> None:
    assert [p.name for p in LAUNCH_FILES] == ['camera_all.launch.py', 'sdp_people.launch.py']
    for path in LAUNCH_FILES:
        args, nodes = _launch(path, {})
        assert [a.name for a in args] == [a.name for a in launch_support.ARGUMENTS]
        camera = next(a for a in args if a.name == 'camera')
        assert camera.choices == list(CAMERA_PRESETS)
        assert {'zed', 'zed_legacy', 'realsense', 'kinect', 'bumblebee'} <= set(camera.choices)
        assert all(a.description for a in args)
        assert [n.executable for n in nodes] == list(_load(path).NODES)
        assert all(n.namespace == '/zed' for n in nodes)  # the default preset's namespace
    with pytest.raises(ValueError, match='camera'):
        _launch(LAUNCH_FILES[0], {'camera': 'no_such_camera'})


def test_managed_and_autostart_arguments(launch_api: None) -> None:
    path = LAUNCH_FILES[0]  # camera_all: the three RGB-D nodes and the detector
    _, nodes = _launch(path, {})
    assert all(n.arguments == [] for n in nodes)  # unmanaged by default: ros2 run unchanged
    _, nodes = _launch(path, {'managed': 'true'})
    args = {n.executable: n.arguments for n in nodes}
    assert args.pop('people_detector') == []  # not a lifecycle node
    assert sorted(args) == ['discovery_node', 'saliency_node', 'sdp_node']
    assert all(a == ['--managed', '--autostart'] for a in args.values())
    _, nodes = _launch(path, {'managed': 'true', 'autostart': 'false'})
    assert all(n.arguments == ['--managed'] for n in nodes if n.executable != 'people_detector')
    _, nodes = _launch(path, {'managed': 'false', 'autostart': 'false'})
    assert all(n.arguments == [] for n in nodes)
    for bad in ({'managed': 'yes'}, {'autostart': '1'}):
        with pytest.raises(ValueError, match='true or false'):
            _launch(path, bad)


@pytest.mark.ros
@pytest.mark.parametrize('camera', sorted(CAMERA_PRESETS))
def test_launched_nodes_match_their_declared_topics(launch_api: None, ros_env: Any,
                                                    camera: str) -> None:
    import rclpy

    classes = _node_classes()
    preset = CAMERA_PRESETS[camera]
    prefix = '/rig/cam0'
    cam_topics = preset.absolute(prefix)
    cases = [('camera_all.launch.py', {'camera': camera, 'camera_prefix': prefix}),
             ('sdp_people.launch.py', {'camera': camera, 'camera_prefix': prefix,
                                       'detector_input': 'crops', 'namespace': '/front'})]
    for launch_file, values in cases:
        _, nodes = _launch(REPO / 'launch' / launch_file, values)
        ns = values.get('namespace', f'/{camera}')
        for n in nodes:
            assert n.package == 'sdp_ros' and n.executable in entry_points.NODES
            assert n.name == n.executable and n.namespace == ns and n.output == 'screen'
            files = [p for p in n.parameters if not isinstance(p, dict)]
            assert len(files) == 1 and Path(files[0]).is_file(), files
            assert Path(files[0]).parent.name == 'config'
            assert list(yaml.safe_load(Path(files[0]).read_text())) == [PARAM_FILE_KEY]
            context = rclpy.Context()
            rclpy.init(context=context)
            try:
                node = classes[n.executable](context=context, cli_args=_cli_args(n))
                try:
                    subs, pubs = node.topic_names()
                    assert node.get_fully_qualified_name() == f'{ns}/{n.name}'
                    values_now = node.values
                finally:
                    node.destroy_node()
            finally:
                rclpy.shutdown(context=context)
            remapped = {dst for _, dst in n.remappings}
            assert remapped <= set(subs), (n.executable, sorted(remapped - set(subs)))
            assert set(subs) == remapped, (n.executable, sorted(set(subs) - remapped))
            assert pubs and all(p.startswith(f'{ns}/{n.name}/') for p in pubs), pubs
            if n.executable == 'people_detector':
                mode = values.get('detector_input', 'rois')
                assert values_now['input_mode'] == mode
                sdp = f'{ns}/sdp_node'
                assert f'{sdp}/rois' in subs
                if mode == 'rois':
                    assert cam_topics['color/image'] in subs
            else:
                assert values_now['depth_mode'] == preset.depth_mode
                assert set(subs) == set(cam_topics.values())
            if n.executable == 'sdp_node':  # context for the detector behind it, if any
                behind = any(m.executable == 'people_detector' for m in nodes)
                assert values_now['margin_px'] == (64 if behind else 0)


@pytest.mark.ros
def test_param_files_reach_a_renamed_node(ros_env: Any, tmp_path: Path) -> None:
    """``-r __node:=front_sdp --params-file config/sdp.yaml`` sets front_sdp's parameters;
    the same values keyed by the node name (``sdp_node:``) would not."""
    import rclpy

    from sdp_ros.nodes.sdp_node import SdpNode

    doc = yaml.safe_load((REPO / 'config' / 'sdp.yaml').read_text())
    doc[PARAM_FILE_KEY]['ros__parameters']['margin_px'] = 17
    wild = tmp_path / 'wild.yaml'
    wild.write_text(yaml.safe_dump(doc))
    by_name = tmp_path / 'by_name.yaml'
    by_name.write_text(yaml.safe_dump({'sdp_node': doc[PARAM_FILE_KEY]}))
    got = {}
    for label, path in (('wild', wild), ('by_name', by_name)):
        context = rclpy.Context()
        rclpy.init(context=context)
        try:
            node = SdpNode(context=context, cli_args=['--ros-args', '-r', '__node:=front_sdp',
                                                      '-r', '__ns:=/front',
                                                      '--params-file', str(path)])
            try:
                assert node.get_fully_qualified_name() == '/front/front_sdp'
                got[label] = node.get_parameter('margin_px').value
            finally:
                node.destroy_node()
        finally:
            rclpy.shutdown(context=context)
    assert got == {'wild': 17, 'by_name': 0}
