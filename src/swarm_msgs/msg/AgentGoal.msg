# Centralized strategy (strategy: centralized): the goal Omega_i the central node computed for one agent,
# sent every control period on /robot_<i>/goal (reliable, transient local, depth 10; swarm_ros.qos.AGENT_GOAL_QOS).
# The agent only executes it (Eq. 1 towards `goal`); it shifts nothing itself (the central node applied
# Eqs. 15-16 for every agent, swarm_core.strategies.centralized.GoalTable).

std_msgs/Header header      # stamp: sim time t_k of the step whose data it was decided from (in force from
                            # step k + 1); frame_id: "world"
uint32 goals_seq            # the Phase 1 plan (GoalAssignment.seq) the goal comes from; a new one restarts the
                            # agent's synchronised Phase 1 speed (AgentBrain.set_goal)
geometry_msgs/Point goal    # Omega_i, metres, frame "world" (z = 0)
geometry_msgs/Point center  # the circle centre the goal is placed around (the region in force), metres
uint32 region_seq           # the region whose shift the goal includes: 1 = the Phase 1 circle, >= 2 a Phase 2
                            # circle (the agent then runs at the full top speed v_max)
