#!/usr/bin/env bash
# Create or reuse .venv from the pinned requirements, then build sdp_ros with colcon so that
# install/sdp_ros/lib/sdp_ros/<exe> exists where `ros2 run` looks. Idempotent and quick when
# nothing changed.
set -euo pipefail
cd "$(dirname "$0")/.."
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
echo "[setup] colcon build"
# shellcheck disable=SC1091
source .venv/bin/activate
colcon --log-base log build --base-paths . --build-base build --install-base install \
  --event-handlers console_cohesion- summary- status- terminal_title- desktop_notification- \
  >log/colcon_build.out 2>&1 || { cat log/colcon_build.out; exit 1; }
test -x install/sdp_ros/lib/sdp_ros/passthrough_node
echo '[setup] done: source tools/env.sh to use sdp_ros from this checkout'
