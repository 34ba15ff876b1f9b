"""Test support for the sdp_ros suite: live-node helpers, small bags, reference encodings.

Importable from every test because ``pytest.ini`` puts ``test/`` on ``sys.path``
(``pythonpath = test``). The package under test never imports it.
"""
