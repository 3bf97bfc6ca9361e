# Several agents' samples of one per-robot topic in one message: an agent_group process's step outputs in
# lockstep (parameter agent_batch; swarm_ros.batch). Published on /agent_group_<a>to<b>/<topic> by the group's
# own node, read by world_sim (which records every entry under /robot_<i>/<topic>, so the bag is the same as
# without batches), the central node and the master (scans).
# Entry j is agent agent_ids[j]'s message on /robot_<id>/<topic>: exactly the CDR bytes that agent would
# have published there, encapsulation header included: data[offsets[j]:offsets[j + 1]] (offsets has one
# element more than agent_ids, the first 0 and the last the length of data).

builtin_interfaces/Time stamp  # sim time t_k of the step every entry belongs to
string topic                   # the per-robot topic below /robot_<i>: "cmd_vel" or "scan"
string type                    # the entries' type: "geometry_msgs/msg/TwistStamped" or "sensor_msgs/msg/LaserScan"
uint32[] agent_ids
uint32[] offsets
uint8[] data
