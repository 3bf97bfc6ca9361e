# A short open-ground mission (about 31 s of sim time at N = 4) for quick real-time checks:
# scripts/realtime_sweep.py --quick flies it on a loaded machine (test/test_realtime_sweep_quick.py).
name: short_field
description: Open ground, no obstacles, T 30 m away (quick real-time checks).
seed: 1
bounds: {min: [-15.0, -15.0], max: [45.0, 45.0]}
obstacles: []
starts:
  region: {min: [-4.0, -4.0], max: [4.0, 4.0]}
  min_spacing: 0.5
target: [20.0, 20.0]
footprint:
  rectangle: {width: 10.0, height: 6.0}
params:
  k_c: 5.0
  k_r: 2.5
  r_s: 0.0575
  m: 8
  r_c: 8.5
  n: 49
  n_agents: 4
  sensor_range: 25.0
  agent_radius: 0.025
  v_max: 1.5
  dt: 0.05
  phase2_step: 0.6
  replan_period: 0.5
  circle_margin: 0.3
  accumulate_points: true
  convergence_tol: 0.01
  load_duration: 1.0
  arrival_tol: 0.5
  max_time: 300.0
  matching: squared
  phase1_sync: true
