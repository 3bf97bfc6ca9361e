"""swarm_sim: the world simulation node, its MCAP recorder and RViz markers."""
