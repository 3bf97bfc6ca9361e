# Decentralized strategy (strategy: decentralized): one round of an agent's flood to its neighbours, on
# /robot_<i>/flood (reliable, transient local, depth 50; swarm_ros.qos.NEIGHBOUR_QOS). FloodSet
# (swarm_core.strategies.graph.FloodAgent): in round r the sender passes on the inputs it learned in
# round r - 1 (its own in round 1). Every agent subscribes to every other agent's topic and takes a
# message only when it is one of `to` (the sender's neighbours in the step's communication graph).

std_msgs/Header header   # stamp: sim time t_k of the step the exchange belongs to; frame_id "world"
uint32 step              # k
int32 agent_id           # the sender
string kind              # plan | load | start (Phase 1 decisions) | scan (the Phase 2 scan round)
uint32 round             # 1-based within the step's exchange of this kind
int32[] to               # the receivers (one message each in the traffic count)
int32[] ids              # the agents whose inputs it carries
float64[] poses          # plan, scan: x, y per id (metres, frame "world")
float64[] ranges         # plan, scan: the m ranges of each id's scan (metres, Eq. 2), id by id
bool[] flags             # load, start: each id's yes flag
