# Lockstep barrier: a planning node (central node, master agent) says it has finished sim step
# `step` and lists the sequence numbers of everything it has published so far. Published on
# /swarm/step_ack, reliable, volatile, depth 100. Agents' cmd_vel serves as their own ack.
# Outside lockstep (real robots) these messages are informative only.

std_msgs/Header header      # stamp: sim time t_k of the step acknowledged; frame_id: "world"
string node                 # "central" or "robot_<i>"
uint64 step                 # sim step number acknowledged
uint32 goals_seq            # latest GoalAssignment.seq published by this node (0 = none)
uint32 region_seq           # latest VirtualRegion.seq published by this node (0 = none)
uint32 load_seq             # latest ObjectLoad.seq published by this node (0 = none)
uint32 master_term          # latest MasterDesignation.term published by this node (0 = none)
string failure              # "" normally; else the planner could not plan this step and stops: the mission's
                            # failure reason (swarm_core.reasons, the headless runner's text), which the sim ends with
