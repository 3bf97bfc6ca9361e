# Decentralized strategy (strategy: decentralized): one consensus round of an agent in a Phase 2 step,
# on /robot_<i>/consensus (reliable, transient local, depth 50; swarm_ros.qos.NEIGHBOUR_QOS;
# swarm_core.strategies.graph.ConsensusAgent). Taken by the agents named in `to`.

std_msgs/Header header       # stamp: sim time t_k of the step; frame_id "world"
uint32 step                  # k
int32 agent_id               # the sender
uint32 round                 # r, 1-based
int32[] to                   # the receivers: the sender's neighbours in the step's graph
float64 x                    # the sender's value x_i^(r): a circle centre, metres, frame "world"
float64 y
uint8[] modes                # per agent 0..N-1: its proposal's mode (VirtualRegion MODE_*), 255 = not known yet
uint32 agree_first_round     # the first round the rows below describe
uint8[] agree                # rows of N from agree_first_round on: 1 = that agent is known to have had every
                             # edge within consensus_tol in that round (the stopping bits' flood)
