#!/usr/bin/env bash
# Create or reuse .venv from the pinned requirements, build vision_msgs where the ROS install has
# none (interfaces/README.md), then build sdp_ros with colcon so that
# install/sdp_ros/lib/sdp_ros/<exe> exists where `ros2 run` looks. Idempotent and quick when
# nothing changed.
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT="$(pwd)"
PY="${PYTHON:-python3}"
if [ ! -x .venv/bin/python ]; then
  echo '[setup] creating .venv'
  "$PY" -m venv .venv
fi
stamp=.venv/.sdp_requirements.sha256
want="$(cat requirements.txt requirements-dev.txt | sha256sum | cut -d' ' -f1)"
if [ ! -f "$stamp" ] || [ "$(cat "$stamp")" != "$want" ]; then
  echo '[setup] installing pinned requirements (first run takes ~1 min)'
  .venv/bin/python -m pip install --quiet --disable-pip-version-check --upgrade 'pip==25.3' 2>&1 \
    | grep -v 'is ignored: it is neither' || true
  .venv/bin/python -m pip install --quiet --disable-pip-version-check -r requirements-dev.txt 2>&1 \
    | grep -v 'is ignored: it is neither' || true
  .venv/bin/python -c 'import rclpy, cv2, skimage, rosbags, sensor_msgs.msg, stereo_msgs.msg'
  echo "$want" > "$stamp"
fi
mkdir -p log
# shellcheck disable=SC1091
source .venv/bin/activate
colcon_build() {  # colcon_build <log name> <base path> [colcon args...]
  local name="$1" base="$2"
  shift 2
  # --base-paths names the package folder itself: crawling the checkout would also walk .venv.
  colcon --log-base log build --base-paths "$base" --build-base build --install-base install \
    --event-handlers console_cohesion- summary- status- terminal_title- desktop_notification- \
    "$@" >"log/colcon_$name.out" 2>&1 || { cat "log/colcon_$name.out"; exit 1; }
}

# vision_msgs: a ROS 2 install has it (ros-$ROS_DISTRO-vision-msgs); the PyPI wheels do not.
# Check the import without this checkout's own install on the path; a vision_msgs that another
# checkout's setup.sh built (its prefix has our stamp file) does not count.
py_without_ours="$(printf '%s' "${PYTHONPATH:-}" | tr ':' '\n' \
  | { grep -v "^$ROOT/install/" || true; } | paste -sd: -)"
if PYTHONPATH="$py_without_ours" .venv/bin/python -c '
import pathlib, sys
import vision_msgs.msg
prefix = pathlib.Path(vision_msgs.__file__).resolve().parents[4]
sys.exit(1 if (prefix / ".sdp_sources.sha256").exists() else 0)' 2>/dev/null; then
  if [ -d install/vision_msgs ]; then
    echo '[setup] vision_msgs comes from the ROS install: removing the local build'
    rm -rf install/vision_msgs build/vision_msgs
  fi
else
  # rebuilt when its sources, the pinned ROS wheels or the interpreter change
  vm_stamp=install/vision_msgs/.sdp_sources.sha256
  vm_want="$( (find interfaces/vision_msgs -type f -print0 | sort -z | xargs -0 sha256sum; \
    grep -h '^ros-' requirements.txt requirements-dev.txt; uname -m; \
    .venv/bin/python -c 'import sys; print(sys.version)') | sha256sum | cut -d' ' -f1)"
  # A finished build is kept in the user's cache (like pip's wheel cache; the install tree is
  # relocatable: no RPATH, the libraries are found through LD_LIBRARY_PATH / AMENT_PREFIX_PATH),
  # so a second clone on this machine copies it instead of compiling. SDP_BUILD_CACHE=off
  # always builds; SDP_CACHE_DIR moves the cache.
  vm_cache="${SDP_CACHE_DIR:-${XDG_CACHE_HOME:-$HOME/.cache}/sdp_ros}/vision_msgs-$vm_want"
  if [ ! -f "$vm_stamp" ] || [ "$(cat "$vm_stamp")" != "$vm_want" ]; then
    rm -rf install/vision_msgs
    if [ "${SDP_BUILD_CACHE:-}" != off ] && [ -f "$vm_cache/.sdp_sources.sha256" ]; then
      echo "[setup] vision_msgs: copying the build cached in $vm_cache"
      mkdir -p install && cp -a "$vm_cache" install/vision_msgs
    else
      echo '[setup] building vision_msgs from interfaces/ (no vision_msgs here; ~1-2 min once)'
      start=$SECONDS
      # The rosidl CMake code finds its typesupports through the ament index of the venv.
      AMENT_PREFIX_PATH="$ROOT/.venv${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}" \
        colcon_build vision_msgs interfaces/vision_msgs \
        --cmake-args -DBUILD_TESTING=OFF -DCMAKE_BUILD_TYPE=Release
      echo "$vm_want" > "$vm_stamp"
      echo "[setup] vision_msgs built in $((SECONDS - start)) s"
      if [ "${SDP_BUILD_CACHE:-}" != off ]; then
        mkdir -p "$(dirname "$vm_cache")" && tmp="$(mktemp -d "$vm_cache.XXXXXX")" \
          && cp -a install/vision_msgs/. "$tmp/" && mv -T "$tmp" "$vm_cache" 2>/dev/null \
          || rm -rf "${tmp:-}"
      fi
    fi
    echo "$vm_want" > "$vm_stamp"
  fi
fi

echo "[setup] colcon build"
colcon_build sdp_ros .
test -x install/sdp_ros/lib/sdp_ros/passthrough_node
echo '[setup] done: source tools/env.sh to use sdp_ros from this checkout'
