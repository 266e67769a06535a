# expect: model: t10_m: missing: 'file' needs T10's place in the mount body (m)
# Two-joint limbs through the MJX backend: the paper's four mounts, each limb a shoulder and
# an elbow hinge with real link masses and inertias (configs/two_joint.xml). Limb #2's
# shoulder makes the paper's disturbing swing (0 -> 90 deg in 2.5 s); its elbow holds
# straight; the layer samples accelerations for the six shoulder and elbow joints of limbs
# #1, #3 and #4, each inside its own box and band.
#   srl-jax simulate --config configs/two_joint.yaml --case 2-1
name: two_joint
backend: mjx
model: {file: two_joint.xml, mount_body: harness}

joints:                       # in the model's qpos order
  - {name: limb1_shoulder}
  - {name: limb1_elbow, alpha_max_deg_s2: 30.0, delta_max_deg: 30.0}
  - {name: limb2_shoulder}    # the disturbance (below)
  - {name: limb2_elbow, role: fixed}
  - {name: limb3_shoulder}
  - {name: limb3_elbow, alpha_max_deg_s2: 30.0, delta_max_deg: 30.0}
  - {name: limb4_shoulder}
  - {name: limb4_elbow, alpha_max_deg_s2: 30.0, delta_max_deg: 30.0}

disturbance: {limb: limb2_shoulder, target_deg: 90.0, duration_s: 2.5}

planner:
  n_candidates: 3000
  horizon: 1
  control_period_s: 0.01
  n_steps: 250
  alpha_max_deg_s2: 20.0      # shoulders (elbows: 30, above)
  delta_max_deg: 20.0         # shoulders (elbows: 30, above)
  feasibility: braking
  activation: always

# Initial angles and rates of the six compensating joints, in order:
# limb1 shoulder, limb1 elbow, limb3 shoulder, limb3 elbow, limb4 shoulder, limb4 elbow.
cases:
  "1-1": {theta0_deg: [0, 0, 0, 0, 0, 0], omega0_deg_s: [0, 0, 0, 0, 0, 0], compensate: true}
  "1-2": {theta0_deg: [0, 0, 0, 0, 0, 0], omega0_deg_s: [0, 0, 0, 0, 0, 0], compensate: false}
  "2-1": {theta0_deg: [40, 20, -70, -10, -20, 15], omega0_deg_s: [10, 0, -10, 5, 20, 0],
          compensate: true}
  "2-2": {theta0_deg: [40, 20, -70, -10, -20, 15], omega0_deg_s: [10, 0, -10, 5, 20, 0],
          compensate: false}
mass_sweep_percent_bm: []
