"""Fail if a pure algorithm module (sdp_ros/*.py) imports rclpy (directly or transitively)."""
import pathlib
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parent.parent
# Modules that are ROS-side by design (they talk to a live graph).
ROS_SIDE = {'replay', 'testing', 'demo', 'benchmark', 'latency', 'soak'}

bad = []
for path in sorted((ROOT / 'sdp_ros').glob('*.py')):
    mod = path.stem
    if mod in ROS_SIDE or mod == '__init__':
        continue
    code = (f'import sys; import sdp_ros.{mod}; '
            "sys.exit(1 if any(m == 'rclpy' or m.startswith('rclpy.') for m in sys.modules) "
            'else 0)')
    if subprocess.run([sys.executable, '-c', code], cwd=ROOT).returncode != 0:
        bad.append(mod)
if bad:
    sys.exit('pure modules importing rclpy: ' + ', '.join(bad))
print('pure modules import no rclpy')
