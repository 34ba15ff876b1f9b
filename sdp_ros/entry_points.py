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
    'sdp-make-bags': 'sdp_ros.data.bag_gen:main',
    'sdp-replay': 'sdp_ros.tools.replay:main',
    'sdp-process': 'sdp_ros.tools.process:main',
    'sdp-benchmark': 'sdp_ros.tools.benchmark:main',
    'sdp-demo': 'sdp_ros.tools.demo:main',
    'sdp-evaluate': 'sdp_ros.evaluation.cli:main',
    'sdp-soak': 'sdp_ros.tools.soak:main',
}
