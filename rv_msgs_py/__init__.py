"""rv-rig interface contract: units, definitions of the reported quantities, topics, QoS, message layouts.

This package depends on numpy only (and, in its ROS modules, on the standard ROS message packages).
"""
