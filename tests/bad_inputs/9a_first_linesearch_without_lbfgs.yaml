# expect: planner.plan.first_linesearch: value 'backtracking' is not allowed without L-BFGS iterations in the first plan
# A line search for the first plan's L-BFGS iterations, where its descents are Adam's and none is polished.
name: paper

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
  n_candidates: 3000          # candidates per control step (0: nominal, 1: previous)
  kind: rh_hybrid
  plan: {first_steps: 150, first_linesearch: backtracking}   # needs L-BFGS iterations
  horizon: 1                  # control periods each candidate is held and scored over
  control_period_s: 0.01
  n_steps: 250                # 2.5 s
  alpha_max_deg_s2: 20.0
  delta_max_deg: 20.0
  feasibility: braking        # band + stopping condition; "paper" for the band alone
  activation: always          # the paper's cases; "rate" with rate_threshold_nm_s
  rate_threshold_nm_s: 0.0

# The paper's Table I: angles and rates of limbs #1, #3, #4 (the paper prints the rates in
# deg/s^2; they are rates, deg/s).
cases:
  "1-1": {theta0_deg: [0, 0, 0], omega0_deg_s: [0, 0, 0], compensate: true}
  "1-2": {theta0_deg: [0, 0, 0], omega0_deg_s: [0, 0, 0], compensate: false}
  "2-1": {theta0_deg: [40, -70, -20], omega0_deg_s: [10, -10, 20], compensate: true}
  "2-2": {theta0_deg: [40, -70, -20], omega0_deg_s: [10, -10, 20], compensate: false}

# Fig. 2(a): the cases over limb mass (every limb), percent of body mass.
mass_sweep_percent_bm: [5, 10, 15, 20]
