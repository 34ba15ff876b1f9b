# Source-able environment for running sdp_ros from this checkout (after tools/setup.sh).
# Sets up what `source install/setup.bash` would on a Jazzy machine, plus the DDS settings.
_SDP_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
export SDP_ROOT="$_SDP_ROOT"
export VIRTUAL_ENV="$_SDP_ROOT/.venv"
export PATH="$_SDP_ROOT/.venv/bin:$_SDP_ROOT/install/sdp_ros/lib/sdp_ros:$PATH"
# Every package colcon installed here (sdp_ros; vision_msgs where tools/setup.sh built it).
for _SDP_PREFIX in "$_SDP_ROOT"/install/vision_msgs "$_SDP_ROOT"/install/sdp_ros; do
  [ -d "$_SDP_PREFIX" ] || continue
  _SDP_PY="$(ls -d "$_SDP_PREFIX"/lib/python3*/site-packages 2>/dev/null | head -n1)"
  case ":${PYTHONPATH:-}:" in
    *":$_SDP_PY:"*) ;;
    *) [ -n "$_SDP_PY" ] && export PYTHONPATH="${_SDP_PY}${PYTHONPATH:+:$PYTHONPATH}" ;;
  esac
  case ":${AMENT_PREFIX_PATH:-}:" in
    *":$_SDP_PREFIX:"*) ;;
    *) export AMENT_PREFIX_PATH="$_SDP_PREFIX${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}" ;;
  esac
  # Interface packages: their typesupport libraries are loaded by name.
  if ls "$_SDP_PREFIX"/lib/*.so >/dev/null 2>&1; then
    case ":${LD_LIBRARY_PATH:-}:" in
      *":$_SDP_PREFIX/lib:"*) ;;
      *) export LD_LIBRARY_PATH="$_SDP_PREFIX/lib${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}" ;;
    esac
  fi
done
# Keep DDS discovery on this machine; 720p over shared memory (see config/).
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export FASTRTPS_DEFAULT_PROFILES_FILE="$_SDP_ROOT/config/fastdds_localhost_shm.xml"
export RMW_IMPLEMENTATION="${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}"
unset _SDP_ROOT _SDP_PY _SDP_PREFIX
