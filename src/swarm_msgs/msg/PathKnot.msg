# One knot of a timed plan's circle path (swarm_core/timed_plan.py): the circle centre is at (x, y)
# at time t and moves linearly to the next knot. Carried by VirtualRegion.path.
# (A struct, not a flat float64[]: an empty float64 sequence followed by another field does not
# decode in the rosbags reader, whose alignment of it differs from Fast CDR's.)

float64 t  # sim s (the node clock in real time)
float64 x  # metres, frame "world"
float64 y  # metres, frame "world"
