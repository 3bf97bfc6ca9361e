"""ROS glue every node of the swarm shares: message conversions, QoS, topic names, node set-up, CDR fast paths."""
