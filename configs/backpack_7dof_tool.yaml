# configs/backpack_7dof.yaml with a 3 kg tool in the right hand (backpack_7dof_tool.xml):
# the compensating arm's actuator limits bind. In case 2-1 (the arm raised) the tool asks
# 0.92 of the shoulder's 39 N m at the start, and a 20 deg deviation can ask more than the
# limit; the planner keeps every joint within its limit at every step
# (tests/test_models.py, benchmarks/limits.py).
name: backpack_7dof_tool
backend: mjx

model:
  file: backpack_7dof_tool.xml     # MJCF or URDF, relative to this file
  mount_body: backpack         # the body the arms hang from, carried by the wearer
  t10_m: [0.13, 0.0, -0.209]   # T10 in the backpack frame (m): in front of and below it

joints:                        # roles by name pattern (fnmatch), in this order of precedence:
  compensating: ["right_*"]    # the disturbing joint, then compensating, then fixed
  fixed: ["left_*"]

disturbance: {limb: left_Actuator2, target_deg: 90.0, duration_s: 2.5}

planner:                       # configs/recommended.yaml's (the peak guard its default)
  kind: rh_hybrid              # receding horizon over the rest of the episode: it keeps the
  plan:                        # actuator limits (docs/planners.md, "Actuator limits")
    horizon_s: 2.5
    knot_period_s: 0.1
    interpolation: cubic
    probe_fraction: 0.5
    peak_guard: true           # max |M| never above the uncompensated episode's
  n_candidates: 8
  sampler: {std_fraction: 0.3}
  refine: {steps: 3, optimizer: adam, learning_rate: 0.05}
  control_period_s: 0.01
  n_steps: 250
  alpha_max_deg_s2: 20.0
  delta_max_deg: 20.0
  feasibility: braking
  activation: always

# The right arm's seven joints (Actuator1..7): hanging still, and a moving posture.
cases:
  "1-1": {theta0_deg: [0, 0, 0, 0, 0, 0, 0], omega0_deg_s: [0, 0, 0, 0, 0, 0, 0]}
  "1-2": {theta0_deg: [0, 0, 0, 0, 0, 0, 0], omega0_deg_s: [0, 0, 0, 0, 0, 0, 0],
          compensate: false}
  "2-1": {theta0_deg: [10, 30, -20, 60, 0, 20, 0], omega0_deg_s: [5, -5, 0, 10, 0, -5, 0]}
  "2-2": {theta0_deg: [10, 30, -20, 60, 0, 20, 0], omega0_deg_s: [5, -5, 0, 10, 0, -5, 0],
          compensate: false}
mass_sweep_percent_bm: []
