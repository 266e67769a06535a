# expect: objective.terms[4].kind: value 'knee_moment' is not allowed; allowed: 't10_moment', 'l5s1_moment', 'moment', 'cop_shift', 'lumbar_total', 'jerk', 'com_support' or 'margin'
# The paper's system and cases with the recommended planner (recommended.yaml), minimising
# a balance-aware objective instead of |M| about T10 alone (srl_jax.task.objective,
# docs/model.md "Objectives"): the moments about T10 and about L5/S1, the shift of the
# centre of pressure under the wearer's feet, and the robot's jerk. The offline optimum
# (srl-jax optimum) minimises the same sum.
name: balance

human:
  table: ansur2_male          # ANSUR II men (shipped, see srl_jax/data/README.md)
  percentile: 50              # 5, 50 or 95: another body is a one-line change
  t10_height_fraction: 0.70   # T10 height as a fraction of stature (estimate) ...
  t10_height_rounding_m: 0.01 # ... rounded to the centimetre: 0.70 x 1.755 m -> 1.23 m
  harness_offset_m: 0.13      # mounts behind T10: back surface + harness
  overrides: {}               # e.g. {body_mass: 82.2} (SI units)

gravity_m_s2: [0.0, 0.0, -9.81]

# Each limb: a hinge with a point mass at its COM. Axis +y, zero direction -z (hanging
# down), so +theta swings the COM backwards. Length = thumb-tip reach, COM at half length.
limbs:
  - {name: "1", mount: upper_right, axis: [0, 1, 0], zero_direction: [0, 0, -1],
     mass_percent_bm: 10, length: thumb_tip_reach, com_fraction: 0.5}
  - {name: "2", mount: upper_left, axis: [0, 1, 0], zero_direction: [0, 0, -1],
     mass_percent_bm: 10, length: thumb_tip_reach, com_fraction: 0.5}
  - {name: "3", mount: lower_right, axis: [0, 1, 0], zero_direction: [0, 0, -1],
     mass_percent_bm: 10, length: thumb_tip_reach, com_fraction: 0.5}
  - {name: "4", mount: lower_left, axis: [0, 1, 0], zero_direction: [0, 0, -1],
     mass_percent_bm: 10, length: thumb_tip_reach, com_fraction: 0.5}

# Limb #2 swings back from rest at 0 to 90 deg in 2.5 s at constant acceleration, then holds.
disturbance: {limb: "2", target_deg: 90.0, duration_s: 2.5}

planner:
  kind: rh_hybrid             # receding horizon: predictive sampling, then gradient steps
  plan:
    horizon_s: 2.5            # plan to the episode's end (the window stops counting there)
    knot_period_s: 0.1        # one knot every 10 control periods
    interpolation: cubic      # Catmull-Rom through the knots (zoh, linear: docs/planners.md)
    probe_fraction: 0.5       # also score the 8 plans holding +-0.5 alpha_max on each limb
  n_candidates: 8             # plans per step: the shifted previous plan, the nominal, 6 drawn
  sampler: {std_fraction: 0.3}                               # draws: 0.3 alpha_max per knot
  refine: {steps: 3, optimizer: adam, learning_rate: 0.05}   # then 3 projected Adam steps
  control_period_s: 0.01
  n_steps: 250                # 2.5 s
  alpha_max_deg_s2: 20.0
  delta_max_deg: 20.0
  feasibility: braking        # band + stopping condition; "paper" for the band alone
  activation: always          # the paper's cases; "rate" with rate_threshold_nm_s
  rate_threshold_nm_s: 0.0

# A weighted sum of terms (weights in N m per unit of the term). 500 N m per metre of CoP
# shift makes 1 cm of shift count as 5 N m of moment; 0.02 N m per rad/s^3 of jerk.
objective:
  terms:
    - {kind: t10_moment, weight: 1.0}
    - {kind: l5s1_moment, weight: 1.0, axis_weights: [1.0, 1.0, 0.5]}  # axial moment halved
    - {kind: cop_shift, weight: 500.0}
    - {kind: jerk, weight: 0.02}
    - {kind: knee_moment, weight: 1.0}

# The paper's Table I: angles and rates of limbs #1, #3, #4 (the paper prints the rates in
# deg/s^2; they are rates, deg/s).
cases:
  "1-1": {theta0_deg: [0, 0, 0], omega0_deg_s: [0, 0, 0], compensate: true}
  "1-2": {theta0_deg: [0, 0, 0], omega0_deg_s: [0, 0, 0], compensate: false}
  "2-1": {theta0_deg: [40, -70, -20], omega0_deg_s: [10, -10, 20], compensate: true}
  "2-2": {theta0_deg: [40, -70, -20], omega0_deg_s: [10, -10, 20], compensate: false}

# Fig. 2(a): the cases over limb mass (every limb), percent of body mass.
mass_sweep_percent_bm: [5, 10, 15, 20]
