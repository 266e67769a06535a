# expect: planner.plan.sensed_guard: value True is not allowed without the peak guard
# configs/bending.yaml asking for the guard on its sensed trunk with the peak guard off.
name: bending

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
    peak_guard: false
    sensed_guard: true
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

# The trunk: a minimum-jerk bend to 40 deg forward from 0.2 s over 1 s, held 0.5 s, and
# back by 2.7 s. Angles: flexion (forward +), lateral (right +), axial (left +), in that
# order, about L5/S1 (wearer.motion.pivot_m: another point of H).
wearer:
  motion: {kind: bend, flexion_deg: 40, start_s: 0.2, duration_s: 1.0, hold_s: 0.5}
  sensing:
    future: predicted         # known (the oracle) | predicted (Kalman filter) | still
    noise_deg: 0.5            # the IMU's white noise on the angles ...
    noise_deg_s: 2.0          # ... and on the rates
    latency_steps: 1          # readings one control period late
    seed: 0                   # of the IMU's noise
    disturbance_future: known # limb 2's swing known in advance (predicted: seen as it happens)

# The paper's Table I: angles and rates of limbs #1, #3, #4 (the paper prints the rates in
# deg/s^2; they are rates, deg/s). "lateral": case 2-1 during a 25 deg bend to the right;
# "recorded": case 2-1 during a recorded-style motion (configs/motions/: a synthetic
# stand-in, not a measurement).
cases:
  "1-1": {theta0_deg: [0, 0, 0], omega0_deg_s: [0, 0, 0], compensate: true}
  "1-2": {theta0_deg: [0, 0, 0], omega0_deg_s: [0, 0, 0], compensate: false}
  "2-1": {theta0_deg: [40, -70, -20], omega0_deg_s: [10, -10, 20], compensate: true}
  "2-2": {theta0_deg: [40, -70, -20], omega0_deg_s: [10, -10, 20], compensate: false}
  lateral:
    theta0_deg: [40, -70, -20]
    omega0_deg_s: [10, -10, 20]
    wearer:
      motion: {kind: bend, lateral_deg: 25, start_s: 0.2, duration_s: 1.0, hold_s: 0.5}
      sensing: {future: predicted, noise_deg: 0.5, noise_deg_s: 2.0, latency_steps: 1}
  recorded:
    theta0_deg: [40, -70, -20]
    omega0_deg_s: [10, -10, 20]
    wearer:
      motion: {kind: recorded, file: motions/bend_and_turn.csv}
      sensing: {future: predicted, noise_deg: 0.5, noise_deg_s: 2.0, latency_steps: 1}

# Fig. 2(a): the cases over limb mass (every limb), percent of body mass.
mass_sweep_percent_bm: [5, 10, 15, 20]
