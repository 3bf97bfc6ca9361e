# Open field: no walls on the way, two boxes off the straight line to T. The large object
# (12 m x 8 m, 797 triangle centroids per quadrant under it) and the wide start region (20 m x 20 m,
# 0.3 m spacing, 1089 slots) let the same scenario run with N = 10, 100 or 1000 agents
# (scripts/simulate.py --scenario open_field --agents 1000).
name: open_field
description: >-
  Open ground with two boxes away from the straight line to T = [100, 100]. Rectangular 12 m x 8 m
  object; supports up to 1000 agents.
seed: 3

bounds: {min: [-15.0, -15.0], max: [115.0, 115.0]}   # m, world frame
obstacles:
  - {rectangle: {center: [30.0, 70.0], width: 8.0, height: 8.0}}
  - {rectangle: {center: [75.0, 25.0], width: 10.0, height: 6.0}}

starts:                             # agents scattered near the origin (seeded)
  region: {min: [-10.0, -10.0], max: [10.0, 10.0]}   # m
  min_spacing: 0.3                  # m between any two starts
target: [100.0, 100.0]              # T, Table I

footprint:                          # the carried object, centred on O_c (Assumption 1: fits in 2 r_c)
  rectangle: {width: 12.0, height: 8.0}   # m, half-diagonal 7.2 m <= r_c

params:
  # --- Table I ---
  k_c: 5.0            # 1/s
  k_r: 2.5            # 1/s
  r_s: 0.0575         # m
  m: 8                # beams per agent
  r_c: 8.5            # m
  n: 49               # Theorem 1: n <= r_c / (3 r_s) = 49.3
  n_agents: 10        # N
  # --- left out by the paper (plausible choices, see README "Parameters") ---
  sensor_range: 25.0        # m, >= 2 r_c: a small outdoor 2-D lidar
  agent_radius: 0.025       # m, body radius; closest goals are 2 r_c / (3 n) = 0.116 m apart
  v_max: 1.5                # m/s, top speed of a small mobile robot
  dt: 0.05                  # s, control and integration period (20 Hz)
  phase2_step: 0.6          # m, longest move of the circle per Phase 2 plan
  replan_period: 0.5        # s, master re-plans at 2 Hz (0.6 m / 0.5 s = 1.2 m/s < v_max)
  circle_margin: 0.3        # m, clearance of the circle from every sensed obstacle point
  accumulate_points: true   # the fitter remembers obstacle points seen earlier
  convergence_tol: 0.01     # m, Phase 1 converged when every agent is this close to its goal
  load_duration: 1.0        # s, the formation holds still while the object is placed
  arrival_tol: 0.5          # m, target reached within this distance
  strain_tol: 0.02          # 1, object breaks above 2 % change of a support distance
  speed_spread_tol: 0.25    # m/s, object breaks above this max - min agent speed
  max_time: 900.0           # s, mission fails past this sim time
  # --- goal matching and Phase 1 speed law (a documented choice, see README "Parameters") ---
  # The paper's index order (matching: index) lets an agent that arrives late drive through a
  # neighbour already seated 0.116 m away; with minimum-sum-of-squared-distance matching and the
  # synchronised Phase 1 speed limits the paths stay apart (CAPT, Turpin et al. 2014).
  matching: squared         # "index" (paper, Eqs. 11-12), "total", "bottleneck" or "squared"
  phase1_sync: true         # all agents arrive at their Phase 1 goals together
