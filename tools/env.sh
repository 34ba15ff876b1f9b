# Source-able environment for running sdp_ros from this checkout (after tools/setup.sh).
# Sets up what `source install/setup.bash` would on a Jazzy machine, plus the DDS settings.
_SDP_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
export SDP_ROOT="$_SDP_ROOT"
export VIRTUAL_ENV="$_SDP_ROOT/.venv"
export PATH="$_SDP_ROOT/.venv/bin:$_SDP_ROOT/install/sdp_ros/lib/sdp_ros:$PATH"
_SDP_PY="$(ls -d "$_SDP_ROOT"/install/sdp_ros/lib/python3*/site-packages 2>/dev/null | head -n1)"
export PYTHONPATH="${_SDP_PY}${PYTHONPATH:+:$PYTHONPATH}"
case ":${AMENT_PREFIX_PATH:-}:" in
  *":$_SDP_ROOT/install/sdp_ros:"*) ;;
  *) export AMENT_PREFIX_PATH="$_SDP_ROOT/install/sdp_ros${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}" ;;
esac
# Keep DDS discovery on this machine; 720p over shared memory (see config/).
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export FASTRTPS_DEFAULT_PROFILES_FILE="$_SDP_ROOT/config/fastdds_localhost_shm.xml"
export RMW_IMPLEMENTATION="${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}"
unset _SDP_ROOT _SDP_PY
