"""Executables installed into ``lib/sdp_ros`` (read by setup.py and by the layout test).

Pure module: plain data, no imports, so ``setup.py`` can load it without the dependencies.
"""

#: ``ros2 run sdp_ros <name>`` -> ``module:function``.
NODES = {
    'passthrough_node': 'sdp_ros.nodes.passthrough_node:main',
    'saliency_node': 'sdp_ros.nodes.saliency_node:main',
    'discovery_node': 'sdp_ros.nodes.discovery_node:main',
    'sdp_node': 'sdp_ros.nodes.sdp_node:main',
    'people_detector': 'sdp_ros.nodes.people_detector:main',
}

#: Command-line tools; the README's setup also puts them on ``PATH``.
TOOLS = {
    'sdp-make-bags': 'sdp_ros.bag_gen:main',
    'sdp-replay': 'sdp_ros.replay:main',
    'sdp-benchmark': 'sdp_ros.benchmark:main',
    'sdp-demo': 'sdp_ros.demo:main',
    'sdp-evaluate': 'sdp_ros.evaluate:main',
    'sdp-soak': 'sdp_ros.soak:main',
}
