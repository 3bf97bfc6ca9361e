# The world's obstacles, published once by the world sim on /world/obstacles, reliable + transient
# local, depth 1. Agents use it only to simulate their range sensors; planners see scans only.

std_msgs/Header header                  # stamp: sim time of publication; frame_id: "world"
string scenario                         # scenario name
geometry_msgs/Polygon bounds            # outer boundary of the world, metres, frame "world"
geometry_msgs/Polygon[] obstacles       # obstacle polygons (simple, any orientation), metres, frame "world"
geometry_msgs/Point target              # the target T, metres, frame "world"
