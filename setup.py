"""ament_python build script for sdp_ros."""
from glob import glob
import os

from setuptools import find_packages, setup

PACKAGE = 'sdp_ros'

# Executables: `ros2 run sdp_ros <name>` finds them in lib/sdp_ros (see setup.cfg).
_ENTRY = {}
with open(os.path.join(os.path.dirname(os.path.abspath(__file__)), PACKAGE,
                       'entry_points.py'), encoding='utf-8') as f:
    exec(f.read(), _ENTRY)
NODES, TOOLS = _ENTRY['NODES'], _ENTRY['TOOLS']

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
        (os.path.join('share', PACKAGE, 'config'), sorted(glob('config/*'))),
        (os.path.join('share', PACKAGE, 'launch'), sorted(glob('launch/*.launch.py'))),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='sdp_ros developers',
    maintainer_email='dev@sdp-ros.local',
    description='RGB-D visual attention nodes: SDP, late-fusion discovery, BD saliency.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [f'{k} = {v}' for k, v in {**NODES, **TOOLS}.items()],
    },
)
