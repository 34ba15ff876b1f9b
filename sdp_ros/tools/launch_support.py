"""What the launch files in ``launch/`` start: plain data plus one ``launch`` adapter.

``launch/*.launch.py`` call :func:`launch_description` with their node list. It declares
:data:`ARGUMENTS` and, at launch time (an ``OpaqueFunction``), turns the argument values into one
``launch_ros.actions.Node`` per :class:`NodeSpec` of :func:`node_specs`. Only
:func:`launch_description` imports ``launch`` / ``launch_ros`` (Jazzy; not installable from
PyPI), so the wiring is written once and tested here without them: the test feeds every camera
preset through the launch files with a model of the documented ``launch`` API and starts each
node with the resulting parameter file, name and remaps (test/system/test_launch_files.py).

Wiring, per camera preset (:data:`sdp_ros.messages.topics.CAMERA_PRESETS`):

* every node runs in the namespace ``namespace`` (default: the preset name, e.g. ``/zed``) with
  its ``config/<node>.yaml`` (keyed ``/**``) and ``depth_mode`` of the preset;
* the RGB-D nodes' inputs are remapped to the driver's topics under ``camera_prefix``;
* ``people_detector`` reads sdp_node's ``~/rois`` and either the camera's colour image
  (``detector_input:=rois``: image + Detection2DArray paired by stamp, the default) or
  sdp_node's crops (``detector_input:=crops``), and the camera's depth (or disparity) and
  colour CameraInfo for its metric person-height check.
"""
from __future__ import annotations

from dataclasses import dataclass, field
import os
from typing import Any

from sdp_ros.messages.topics import CAMERA_PRESETS

#: ``sdp_node``'s ``margin_px`` when a people detector runs behind it: the context HOG needs
#: around a person at 1280x720 (docs/nodes/people_detector.md#context-around-the-crops;
#: measured with it: docs/results/benchmark.md, people pipeline).
DETECTOR_MARGIN_PX = 64

__all__ = ['ARGUMENTS', 'LaunchArgument', 'NodeSpec', 'PARAM_FILES', 'launch_description',
           'node_specs']


@dataclass(frozen=True)
class LaunchArgument:
    """One ``DeclareLaunchArgument``: name, default, description, allowed values."""

    name: str
    default: str
    description: str
    choices: tuple[str, ...] | None = None


ARGUMENTS: tuple[LaunchArgument, ...] = (
    LaunchArgument('camera', 'zed', 'camera preset: where the driver publishes colour, depth '
                   '(or disparity) and camera info (zed: zed_wrapper rgb/color/rect/image; '
                   'zed_legacy: older releases, rgb/image_rect_color)', tuple(CAMERA_PRESETS)),
    LaunchArgument('camera_prefix', '', "the driver's topic prefix; empty = the preset's "
                   "default (zed: /zed/zed_node, realsense: /camera/camera, bumblebee: /camera)"),
    LaunchArgument('namespace', '', 'namespace of the sdp_ros nodes; empty = the preset name'),
    LaunchArgument('detector_input', 'rois', "people_detector input: 'rois' (colour image + "
                   "sdp_node's Detection2DArray, paired by stamp) or 'crops' (sdp_node's "
                   'crops)', ('rois', 'crops')),
    LaunchArgument('managed', 'false', "'true': the RGB-D nodes run as lifecycle nodes "
                   '(--managed; configure / activate / deactivate through the lifecycle '
                   'services)', ('true', 'false')),
    LaunchArgument('autostart', 'true', "with managed:=true, 'true' configures and activates "
                   "the nodes at start-up (--autostart); 'false' leaves them unconfigured for a "
                   'lifecycle manager', ('true', 'false')),
)

#: Parameter file (in ``share/sdp_ros/config``) of each node.
PARAM_FILES: dict[str, str] = {
    'sdp_node': 'sdp.yaml',
    'people_detector': 'people_detector.yaml',
    'discovery_node': 'discovery.yaml',
    'saliency_node': 'saliency.yaml',
}

_RGBD_NODES = ('sdp_node', 'discovery_node', 'saliency_node')


@dataclass(frozen=True)
class NodeSpec:
    """The keyword arguments of one ``launch_ros.actions.Node``."""

    executable: str
    name: str
    namespace: str
    parameters: list[Any] = field(default_factory=list)
    remappings: list[tuple[str, str]] = field(default_factory=list)
    package: str = 'sdp_ros'
    arguments: list[str] = field(default_factory=list)  # before --ros-args (e.g. --managed)


def node_specs(executables: tuple[str, ...], values: dict[str, str],
               share_dir: str) -> list[NodeSpec]:
    """The nodes to start for launch-argument ``values`` (defaults of :data:`ARGUMENTS`).

    Parameters
    ----------
    executables : tuple of str
        Nodes of the launch file, among :data:`PARAM_FILES`.
    values : dict
        Launch configuration (argument name -> value); missing ones take their defaults.
    share_dir : str
        ``get_package_share_directory('sdp_ros')``.

    Raises
    ------
    ValueError
        Unknown camera preset, detector input or node.
    """
    v = {a.name: a.default for a in ARGUMENTS}
    v.update({k: str(val) for k, val in values.items() if k in v})
    preset = CAMERA_PRESETS.get(v['camera'])
    if preset is None:
        raise ValueError(f'camera:={v["camera"]!r}: one of {sorted(CAMERA_PRESETS)}')
    for name in ('managed', 'autostart'):
        if v[name] not in ('true', 'false'):
            raise ValueError(f'{name}:={v[name]!r}: true or false')
    if v['detector_input'] not in ('rois', 'crops'):
        raise ValueError(f'detector_input:={v["detector_input"]!r}: rois or crops')
    ns = v['namespace'] or f'/{preset.name}'
    camera = preset.absolute(v['camera_prefix'] or None)
    sdp = f'{ns.rstrip("/")}/sdp_node'
    specs = []
    for exe in executables:
        if exe not in PARAM_FILES:
            raise ValueError(f'no launch wiring for {exe!r}')
        params: list[Any] = [os.path.join(share_dir, 'config', PARAM_FILES[exe])]
        if exe in _RGBD_NODES:
            params.append({'depth_mode': preset.depth_mode})
            if exe == 'sdp_node' and 'people_detector' in executables:
                params.append({'margin_px': DETECTOR_MARGIN_PX})
            remaps = sorted(camera.items())
        else:
            # the detector's metric height check reads the camera's registered depth (or
            # disparity) and colour CameraInfo: wired so that it is on behind SDP
            params.append({'input_mode': v['detector_input'], 'depth_mode': preset.depth_mode})
            remaps = [(k, camera[k]) for k in ('color/camera_info', 'depth/image', 'disparity')
                      if k in camera]
            if v['detector_input'] == 'rois':
                remaps += [('image', camera['color/image']), ('rois', f'{sdp}/rois')]
            else:
                remaps += [(t, f'{sdp}/{t}') for t in ('rois', 'crops/image',
                                                       'crops/camera_info')]
        args = []
        if exe in _RGBD_NODES and v['managed'] == 'true':  # people_detector is not managed
            args = ['--managed'] + (['--autostart'] if v['autostart'] == 'true' else [])
        specs.append(NodeSpec(exe, exe, ns, params, remaps, arguments=args))
    return specs


def launch_description(executables: tuple[str, ...]) -> Any:
    """``LaunchDescription`` of ``executables`` on one camera (``generate_launch_description``).

    Declares :data:`ARGUMENTS`; an ``OpaqueFunction`` reads their values at launch time and
    returns the ``Node`` actions of :func:`node_specs`.
    """
    from ament_index_python.packages import get_package_share_directory
    from launch import LaunchDescription  # type: ignore[attr-defined]  # mypy: launch/ here
    from launch.actions import DeclareLaunchArgument, OpaqueFunction
    from launch_ros.actions import Node

    def nodes(context: Any, *args: Any, **kwargs: Any) -> list[Any]:
        specs = node_specs(executables, dict(context.launch_configurations),
                           get_package_share_directory('sdp_ros'))
        return [Node(package=s.package, executable=s.executable, name=s.name,
                     namespace=s.namespace, parameters=s.parameters,
                     remappings=s.remappings, arguments=s.arguments, output='screen')
                for s in specs]

    declared = []
    for a in ARGUMENTS:
        kw: dict[str, Any] = {'default_value': a.default, 'description': a.description}
        if a.choices:
            kw['choices'] = list(a.choices)
        declared.append(DeclareLaunchArgument(a.name, **kw))
    return LaunchDescription([*declared, OpaqueFunction(function=nodes)])
