"""Measuring the methods as their papers do: metrics, per-method evaluations, baselines and the
``sdp-evaluate`` command. Nothing here is imported at run time by a node."""
