"""swarm_core: the paper's algorithms for cooperative unit-load transport, free of ROS.

See docs/ARCHITECTURE.md for where each equation lives.
"""

__version__ = "0.1.0"
