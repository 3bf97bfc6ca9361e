# A virtual circular region O_c(t) of radius r_c that the swarm occupies (paper Sec. III-A, IV).
# Published by the central node (Phase 1, the first circle) and then by the master agent
# (Phase 2, one per planning step) on /swarm/region, reliable + transient local, depth 1.

uint8 PHASE_1 = 1
uint8 PHASE_2 = 2

# How the fitter found this circle.
uint8 MODE_INITIAL = 0      # first free circle near the swarm (Phase 1)
uint8 MODE_DIRECT = 1       # next free circle towards the target
uint8 MODE_BOUNDARY = 2     # Bug-style boundary following around a blocking obstacle
uint8 MODE_ARRIVED = 3      # the circle is centred on the target
uint8 MODE_BLOCKED = 4      # no free circle exists (Assumption 2 violated); centre is the last one

std_msgs/Header header      # stamp: sim/ROS time the circle was fitted; frame_id: "world"
geometry_msgs/Point center  # circle centre O_c, metres, frame "world" (z = 0)
float64 radius              # r_c, metres
uint32 seq                  # region number: 1 for the Phase 1 circle, then 2, 3, ... per Phase 2 plan
uint8 phase                 # PHASE_1 or PHASE_2
uint8 mode                  # MODE_* above
int32 planner_id            # agent id of the master that fitted it, -1 for the central node
uint32 term                 # the master term it was planned under (0: the central node's Phase 1 circle)
PathKnot[] path             # timed plans (plan_timing "timed"): the circle path's last knots, in time
                            # order (swarm_core/timed_plan.py); empty in step timing
uint8[] signature           # HMAC-SHA256 (32 bytes) of the other fields (canonical form), when the swarm signs
                            # (swarm_key_file; swarm_core/signing.py); empty when it does not
