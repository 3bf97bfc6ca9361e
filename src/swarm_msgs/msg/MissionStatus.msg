# State of the mission, published by the world sim on /swarm/status every step, reliable, depth 10.

uint8 PLANNING = 0          # central node fitting the first circle and assigning goals
uint8 FORMING = 1           # agents converging on their Phase 1 goals (Eq. 1)
uint8 LOADING = 2           # formation converged, object being placed
uint8 TRANSPORTING = 3      # Phase 2, master re-plans and agents translate their goals
uint8 ARRIVED = 4           # object centre within tolerance of the target, object intact
uint8 FAILED = 5            # see failure_reason

std_msgs/Header header      # stamp: sim time of this status; frame_id: "world"
uint8 phase                 # one of the constants above
string phase_name           # the constant's name in lower case, e.g. "transporting"
uint64 step                 # sim step number (lockstep), 0 at the start
float64 progress            # 0..1, share of the start-to-target distance covered by the object or swarm
float64 distance_to_target  # metres from the swarm/object centre to the target T
float64 eta_s               # estimated sim seconds left, negative when unknown
uint32 goals_seq            # seq of the latest GoalAssignment the sim has seen
uint32 region_seq           # seq of the latest VirtualRegion the sim has seen (0 = none yet)
uint32 load_seq             # seq of the latest ObjectLoad the sim has seen
uint32 master_term          # term of the latest MasterDesignation the sim has seen
int32 master_id             # current master, -1 before designation
uint32 collisions           # collisions so far (agent-obstacle plus agent-agent)
float64 min_clearance       # smallest agent-to-obstacle clearance so far, metres
string failure_reason       # empty unless phase == FAILED
# Liveness (lockstep, issue 11; swarm_core.protocol "Lockstep liveness"): the barrier's view, the same for every node
uint32 planner_missed       # steps before this one that the planner in charge did not ack (0 while it is alive)
int32[] silent_agents       # agents the barrier does not wait for at this step (dead, frozen or lost)
int32[] lost_agents         # agents declared lost (silent for agent_timeout), ascending
