"""One robot of the unit-load transport swarm: agent_node, agent_group and the master role."""
