name: paper
seed: 2024
episodes: 6
frames: 300
protocols:
- ideal
- fp
- random
- seq_greedy
- sisa
- sisa_pc
- cadic
- cadic_m
batch: 4
deployment:
  n_subnets: 6
  factory_size_m: 30.0
  subnet_radius_m: 2.0
  device_distance_m:
  - 1.0
  - 2.0
  speed_mps: 3.0
  waypoint_range_m:
  - 2.0
  - 28.0
  mobility: rrwp
channel:
  fc_ghz: 10.0
  clutter_density: 0.35
  clutter_size_m: 10.0
  min_distance_m: 1.0
  pl_floor_los_1m: false
  los: stochastic
  shadowing: correlated
  sigma_los_db: 4.0
  sigma_nlos_db: 5.7
  sigma_shared_db: 3.38
  decorrelation_m: 10.0
  grid_step_m: 1.0
  fading: rayleigh_ar1
radio:
  n_subbands: 3
  blocks_per_subband: 3
  subcarriers_per_block: 12
  scs_hz: 480000.0
  noise_figure_db: 10.0
  p_max_dbm: 0.0
  code_rate: 0.5
  slot_s: 0.0001
  ul_bytes: 64
  dl_bytes: 32
  success: per_block
  retransmission: false
  dl_interference: delivered_ul
control:
  half_lengths_m:
  - 0.05
  - 0.1
  sample_periods_frames:
  - 1
  - 3
  plant1_probability: 0.5
  q_diag:
  - 1.0
  - 10.0
  - 10.0
  - 100.0
  r: 0.1
  init_range: 0.2
  sensor_noise: 0.05
protocol:
  cadic:
    k0: 0.49
    k1: 16.0
    thresholds:
    - 100.0
    - 186.0
    chi: predicted
    min_power_dbm: -25.0
  sisa:
    period_frames: 10
    sweeps: 10
    ratio: victim
    power_control_frames: period
    pc_solver: batched
    pc_noise: split
  seq_greedy:
    period_frames: 10
    interference: per_subband
  signalling_delay_frames: 1
trace:
  lanes:
  - 0
  kinds: null
