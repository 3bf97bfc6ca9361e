# A short velocity trajectory an agent commands for its robot (real time; issue 7 part 3,
# swarm_core/command_trajectory.py). Published beside /robot_<i>/cmd_vel, whose twist equals
# sample 0. The robot side runs, over the period starting at t, sample floor((t - stamp) / dt) of
# the newest trajectory it holds stamped at or before t, so a late or lost command costs only the
# prediction's error instead of a whole period on the previous velocity.
std_msgs/Header header   # stamp: the pose sample the trajectory was computed from (sample 0 applies from it); frame_id: world
float64 dt               # s, sample period (the control period)
float64[] vx             # m/s, world frame: sample j over [stamp + j dt, stamp + (j + 1) dt)
float64[] vy             # m/s, world frame
