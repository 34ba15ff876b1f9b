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
# DDS: by default discovery stays on this machine and 720p goes over shared memory
# (config/fastdds_localhost_shm.xml). SDP_NETWORK=1: discovery on the subnet (plus any
# ROS_STATIC_PEERS you set) and UDP only (config/fastdds_network.xml), for a camera on another
# machine (docs/two_machines.md). SDP_FASTDDS_PROFILE=<file>: that Fast DDS profile instead.
if [ "${SDP_NETWORK:-0}" = "1" ]; then
  export ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET
  _SDP_PROFILE="$_SDP_ROOT/config/fastdds_network.xml"
else
  export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
  _SDP_PROFILE="$_SDP_ROOT/config/fastdds_localhost_shm.xml"
fi
if [ -n "${SDP_FASTDDS_PROFILE:-}" ]; then
  if [ -f "$SDP_FASTDDS_PROFILE" ]; then
    _SDP_PROFILE="$SDP_FASTDDS_PROFILE"
  else
    echo "tools/env.sh: SDP_FASTDDS_PROFILE=$SDP_FASTDDS_PROFILE is not a file; using $_SDP_PROFILE" >&2
  fi
fi
export FASTRTPS_DEFAULT_PROFILES_FILE="$_SDP_PROFILE"
export RMW_IMPLEMENTATION="${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}"
unset _SDP_ROOT _SDP_PY _SDP_PREFIX _SDP_PROFILE
