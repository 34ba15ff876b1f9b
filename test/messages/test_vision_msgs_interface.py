"""The vision_msgs in use is the vision_msgs 4.1 (ROS 2 Jazzy) interface, field for field.

Where tools/setup.sh built interfaces/vision_msgs, this checks our rewrite; on a ROS 2 install
it checks the distribution's package. The RIHS01 type hashes below are those of the upstream
package's generated code (``rosidl_generator_c`` ``*__get_type_hash``, vision_msgs 4.1.x): a
hash covers the names, types and order of a type's fields and of every type it nests (not the
comments), so equal hashes mean a subscriber on a real Jazzy machine sees the same type. The
3-D hashes (Detection3D, Detection3DArray) are the ones published with independent ROS 2
client bindings of Jazzy's vision_msgs; Detection3DArray's covers its nested BoundingBox3D, whose
own hash is what rosidl derives from that same nested description.
"""
from __future__ import annotations

import json
from pathlib import Path

from ament_index_python.packages import get_package_share_directory
import pytest

UPSTREAM_RIHS01 = {
    'Point2D': 'eab0e83f44ab4de92ceaf76dd7d0e7638f2bdd1d16ffbe16c7a136c48e407247',
    'Pose2D': 'b0b5d1d7b4c20dd4fcde3ed1d4b289a919290572007d67a97043814db25d3648',
    'BoundingBox2D': '008eacbb0cf8f26e83795547bed013eec3675485ef386ec056d80eaaf1c1ce2f',
    'ObjectHypothesis': '51da43cec11c01957a64d1e05a24acd18aae7745ec30b74348ad5f6d634f7f90',
    'ObjectHypothesisWithPose':
        '41c12344c0396c48b81df12467c192d99b2a0eb1463c5c37194e4223251c80bc',
    'Detection2D': '0d12b69df5c593b3455b7346fac8205437a7d4bcb09b9e0e0b2dde787ded38ea',
    'Detection2DArray': '214274120007f4a683866481336b70310268cfa107aebe9d594a6acf75bda968',
    'BoundingBox3D': 'bbb73a65c163d7f9bb29009c7bde9f7faa576bd2d23299c4511d19230dab4698',
    'Detection3D': 'ddd703be132ab0b69d33121f1bb034132bfbb3b0ac5f9fb1516005ba1c8a265b',
    'Detection3DArray': '793f5eab9595ac1c0da07873cc859db42eae51f0ee76056db8562515d830e018',
}

#: std_msgs/Header as hashed into the upstream Detection2DArray (same Jazzy std_msgs).
UPSTREAM_HEADER_RIHS01 = 'f49fb3ae2cf070f793645ff749683ac6b06203e41c891e17701b1cb597ce6a01'

FIELDS = {
    'Point2D': {'x': 'double', 'y': 'double'},
    'Pose2D': {'position': 'vision_msgs/Point2D', 'theta': 'double'},
    'BoundingBox2D': {'center': 'vision_msgs/Pose2D', 'size_x': 'double', 'size_y': 'double'},
    'ObjectHypothesis': {'class_id': 'string', 'score': 'double'},
    'ObjectHypothesisWithPose': {'hypothesis': 'vision_msgs/ObjectHypothesis',
                                 'pose': 'geometry_msgs/PoseWithCovariance'},
    'Detection2D': {'header': 'std_msgs/Header',
                    'results': 'sequence<vision_msgs/ObjectHypothesisWithPose>',
                    'bbox': 'vision_msgs/BoundingBox2D', 'id': 'string'},
    'Detection2DArray': {'header': 'std_msgs/Header',
                         'detections': 'sequence<vision_msgs/Detection2D>'},
    'BoundingBox3D': {'center': 'geometry_msgs/Pose', 'size': 'geometry_msgs/Vector3'},
    'Detection3D': {'header': 'std_msgs/Header',
                    'results': 'sequence<vision_msgs/ObjectHypothesisWithPose>',
                    'bbox': 'vision_msgs/BoundingBox3D', 'id': 'string'},
    'Detection3DArray': {'header': 'std_msgs/Header',
                         'detections': 'sequence<vision_msgs/Detection3D>'},
}


def _hashes(name: str) -> dict[str, str]:
    path = Path(get_package_share_directory('vision_msgs')) / 'msg' / f'{name}.json'
    doc = json.loads(path.read_text())
    return {h['type_name']: h['hash_string'] for h in doc['type_hashes']}


@pytest.mark.parametrize('name', sorted(UPSTREAM_RIHS01))
def test_type_hash_equals_upstream(name: str) -> None:
    hashes = _hashes(name)
    assert hashes[f'vision_msgs/msg/{name}'] == 'RIHS01_' + UPSTREAM_RIHS01[name]
    for other, want in UPSTREAM_RIHS01.items():  # every nested vision_msgs type as well
        key = f'vision_msgs/msg/{other}'
        if key in hashes:
            assert hashes[key] == 'RIHS01_' + want, key
    if 'std_msgs/msg/Header' in hashes:
        assert hashes['std_msgs/msg/Header'] == 'RIHS01_' + UPSTREAM_HEADER_RIHS01


@pytest.mark.parametrize('name', sorted(FIELDS))
def test_python_class_has_the_documented_fields(name: str) -> None:
    import vision_msgs.msg

    cls = getattr(vision_msgs.msg, name)
    assert cls.get_fields_and_field_types() == FIELDS[name]
    msg = cls()
    if name == 'BoundingBox2D':
        assert (msg.center.position.x, msg.center.theta, msg.size_x) == (0.0, 0.0, 0.0)
    if name == 'BoundingBox3D':
        assert (msg.center.orientation.w, msg.size.z) == (1.0, 0.0)
    if name == 'ObjectHypothesisWithPose':
        assert msg.pose.pose.orientation.w == 1.0  # geometry_msgs defaults
