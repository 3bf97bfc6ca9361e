# The carried object and its fragility model, published by the world sim on /swarm/object every
# step, reliable, depth 10.

std_msgs/Header header              # stamp: sim time; frame_id: "world"
bool loaded                         # true once the object rides on the formation
bool broken                         # true once strain, speed spread or a collision broke it
string broken_reason                # empty unless broken
geometry_msgs/Pose pose             # object centre and (fixed) orientation, metres, frame "world"
geometry_msgs/Polygon footprint     # footprint outline in frame "world", metres (z = 0)
int32[] supporting_agents           # ids of the agents under the footprint
float64 strain                      # max relative change of supporting-agent distances since loading, 1
float64 strain_tolerance            # strain at which the object breaks, 1
float64 speed_spread                # max minus min agent speed, m/s
float64 speed_spread_tolerance      # spread at which the object breaks, m/s
float64 clearance                   # footprint distance to the nearest obstacle, metres
float64 support_offset              # largest support (pad) offset from the object's fitted rigid motion, metres
float64 support_offset_tolerance    # pad_tol: the offset at which the object breaks (break_criterion rigid_fit), metres
float64 acceleration                # the object centre's acceleration (second difference over dt), m/s^2
