"""ament_python build script for sdp_ros."""
from glob import glob
import os

from setuptools import find_packages, setup

PACKAGE = 'sdp_ros'

# Node executables: `ros2 run sdp_ros <name>` finds them in lib/sdp_ros.
NODES = {
    'passthrough_node': 'sdp_ros.nodes.passthrough_node:main',
}

# Command-line tools (also in lib/sdp_ros; the README's setup puts them on PATH).
TOOLS = {
    'sdp-make-bags': 'sdp_ros.bag_gen:main',
    'sdp-replay': 'sdp_ros.replay:main',
    'sdp-benchmark': 'sdp_ros.benchmark:main',
}

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
        (os.path.join('share', PACKAGE, 'config'), sorted(glob('config/*'))),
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
