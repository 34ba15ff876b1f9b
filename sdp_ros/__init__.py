"""sdp_ros: RGB-D attention for robots without a GPU.

Layers, lowest first; a module imports only from its own layer or lower ones
(``tools/check_layers.py`` enforces it):

:mod:`sdp_ros.algorithms`
    The pure cores: SDP, VOCUS2, late-fusion discovery, BD saliency, people detectors.
    numpy / OpenCV / scikit-image / SciPy only: no rclpy, no message types.
:mod:`sdp_ros.messages`
    Message <-> array conversion, the RGB-D synchronizer, structured outputs, topic names.
:mod:`sdp_ros.nodes`
    The rclpy nodes (``ros2 run sdp_ros <node>``).
:mod:`sdp_ros.data`
    Frames folders, rosbag2 read / write, the synthetic scenes and the bag generator.
:mod:`sdp_ros.evaluation`
    Metrics, the per-method evaluations, baselines, ``sdp-evaluate``.
:mod:`sdp_ros.tools`
    Replay, benchmark, soak, demo and the test harness.
"""

__version__ = '0.1.0'
