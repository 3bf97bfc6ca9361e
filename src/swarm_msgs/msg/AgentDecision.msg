# Decentralized strategy (strategy: decentralized): what one agent holds from step k + 1 after deciding at
# step k, on /robot_<i>/decision (reliable, transient local, depth 10; swarm_ros.qos.AGENT_GOAL_QOS). It is
# also the agent's ack of step k: world_sim's lockstep barrier waits for the N decisions of the step, checks
# they agree and records them (swarm_core.strategies.decentralized_agent.AgentOutcome).

std_msgs/Header header        # stamp: sim time t_k; frame_id "world"
uint32 step                   # k
int32 agent_id
uint32 goals_seq              # 1 once its Phase 1 plan is in force
uint32 load_seq               # 1 once the load is in force
uint32 master_term            # 1 once Phase 2 has started (no master)
uint32 region_seq             # its region in force: 1 = the Phase 1 circle, >= 2 Phase 2 circles
uint8 region_mode             # VirtualRegion MODE_* of the swarm's circle (the same on every agent)
geometry_msgs/Point center    # its own agreed centre (metres, "world")
geometry_msgs/Point goal      # its goal Omega_i (metres, "world"; NaN before a plan)
geometry_msgs/Point plan_center  # the Phase 1 plan's centre, where the object is loaded (NaN before a plan)
uint32 messages               # neighbour messages it sent in step k (one per receiver)
string failure                # why the swarm cannot decide ("" = it can): the mission fails with it
