# expect: limbs[1].mass_percent_bm: -10 %BM is outside the allowed [0.5, 50] %BM
name: paper
human:
  table: ansur2_male
  percentile: 50
  t10_height_fraction: 0.7
  t10_height_rounding_m: 0.01
  harness_offset_m: 0.13
  overrides: {}
gravity_m_s2:
- 0.0
- 0.0
- -9.81
limbs:
- name: '1'
  mount: upper_right
  axis:
  - 0
  - 1
  - 0
  zero_direction:
  - 0
  - 0
  - -1
  mass_percent_bm: 10
  length: thumb_tip_reach
  com_fraction: 0.5
- name: '2'
  mount: upper_left
  axis:
  - 0
  - 1
  - 0
  zero_direction:
  - 0
  - 0
  - -1
  mass_percent_bm: -10
  length: thumb_tip_reach
  com_fraction: 0.5
- name: '3'
  mount: lower_right
  axis:
  - 0
  - 1
  - 0
  zero_direction:
  - 0
  - 0
  - -1
  mass_percent_bm: 10
  length: thumb_tip_reach
  com_fraction: 0.5
- name: '4'
  mount: lower_left
  axis:
  - 0
  - 1
  - 0
  zero_direction:
  - 0
  - 0
  - -1
  mass_percent_bm: 10
  length: thumb_tip_reach
  com_fraction: 0.5
disturbance:
  limb: '2'
  target_deg: 90.0
  duration_s: 2.5
planner:
  n_candidates: 3000
  horizon: 1
  control_period_s: 0.01
  n_steps: 250
  alpha_max_deg_s2: 20.0
  delta_max_deg: 20.0
  feasibility: braking
  activation: always
  rate_threshold_nm_s: 0.0
cases:
  1-1:
    theta0_deg:
    - 0
    - 0
    - 0
    omega0_deg_s:
    - 0
    - 0
    - 0
    compensate: true
  1-2:
    theta0_deg:
    - 0
    - 0
    - 0
    omega0_deg_s:
    - 0
    - 0
    - 0
    compensate: false
  2-1:
    theta0_deg:
    - 40
    - -70
    - -20
    omega0_deg_s:
    - 10
    - -10
    - 20
    compensate: true
  2-2:
    theta0_deg:
    - 40
    - -70
    - -20
    omega0_deg_s:
    - 10
    - -10
    - 20
    compensate: false
mass_sweep_percent_bm:
- 5
- 10
- 15
- 20
