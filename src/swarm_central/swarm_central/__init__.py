"""Phase 1 central controller of the unit-load transport swarm: central_node."""
