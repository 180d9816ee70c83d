name: authors-n15
seed: 6101
episodes: 9000
frames: 1000
protocols:
- ideal
- fp
- random
- seq_greedy
- sisa
- sisa_pc
- cadic
- cadic_m
batch: 256
deployment:
  n_subnets: 15
  devices_per_subnet: 1
  factory_size_m: 30.0
  subnet_radius_m: 2.0
  device_distance_m:
  - 1.0
  - 2.0
  speed_mps: 3.0
  waypoint_range_m:
  - 2.0
  - 28.0
  mobility: centre_drift
  drift_target_m:
  - 15.0
  - 15.0
  drift_clamp_m:
  - 2.0
  - 26.0
  min_ap_distance_m: 0.0
channel:
  fc_ghz: 10.0
  clutter_density: 0.2
  clutter_size_m: 10.0
  min_distance_m: 1.0
  pl_floor_los_1m: true
  los: median
  shadowing: shared
  sigma_los_db: 4.0
  sigma_nlos_db: 5.7
  sigma_shared_db: 3.38
  decorrelation_m: 10.0
  grid_step_m: 1.0
  fading: db_ar1
  dtype: float32
  source: model
  tensor_path: null
  tensor_layout: netsim
  tensor_hold_frames: 1
radio:
  n_subbands: 3
  blocks_per_subband: 3
  subcarriers_per_block: 12
  scs_hz: 480000.0
  noise_figure_db: 10.0
  noise_psd_dbm_hz: -174.0
  p_max_dbm: 0.0
  code_rate: 0.5
  slot_s: 0.0001
  ul_bytes: 64
  dl_bytes: 32
  success: per_packet
  retransmission: true
  dl_interference: ul_active
  ack: false
  ack_nack: false
  ack_slot_s: 3.125e-05
  interference_floor_db: 'off'
  neighbour_refresh_frames: 10
  device_scheduling: minislot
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
  m_cart: 0.5
  m_pole: 0.1
  gravity: 9.8
  max_force: 1000.0
  max_x: 100.0
  fail_angle_deg: 20.0
  fail_x_m: 3.0
  trigger: periodic
  trigger_threshold: 1.0
  plants:
  - cartpole
protocol:
  signalling_delay_frames: 1
  seq_greedy:
    period_frames: 10
    interference: wideband
  sisa:
    reports: auto
    gain_bits: auto
    gain_range_db:
    - -140.0
    - -20.0
    allocate: auto
    timer_offset_frames: 1
    period_frames: 10
    sweeps: 10
    ratio: transmitter
    power_control_frames: first
    pc_solver: batched
    pc_noise: unsplit
  cadic:
    k0: 0.49
    k1: 16.0
    thresholds:
    - 100.0
    - 186.0
    chi: 'true'
    min_power_dbm: -25.0
    params_delivery: auto
    params_retry_frames: 2
    without_params: auto
  cgc:
    reports: auto
    gain_bits: auto
    gain_range_db:
    - -140.0
    - -20.0
    allocate: auto
    timer_offset_frames: 1
    period_frames: 10
    graph: threshold
    isr_threshold_db: -10.0
    k: 2
    strategy: largest_first
  greedy:
    period_frames: 1
    switch_probability: 0.5
    hysteresis_db: 0.0
  nnca:
    period_frames: 1
    k: 2
    switch_probability: 0.5
  wmmse:
    reports: auto
    gain_bits: auto
    gain_range_db:
    - -140.0
    - -20.0
    allocate: auto
    timer_offset_frames: 1
    period_frames: 10
    subbands: sisa
    sweeps: 10
    iterations: 100
    tolerance: 1.0e-06
    starts: 8
  cadic_dchi:
    k0: 0.49
    k1: 16.0
    thresholds: null
    chi: 'true'
    min_power_dbm: -25.0
    params_delivery: auto
    params_retry_frames: 2
    without_params: auto
    chi_bytes: 2
  pair_guard:
    k0: 0.49
    k1: 16.0
    thresholds: null
    chi: predicted
    min_power_dbm: -25.0
    params_delivery: auto
    params_retry_frames: 2
    without_params: auto
    guard_dbm: -60.0
    leave_probability: 0.5
signalling:
  transport: ideal
  kinds: {}
  ref_detection_db: -.inf
  ref_missed: auto
  ideal:
    delay_frames: 1
  backhaul:
    topology: star
    latency_us: 0
    capacity_bits_per_frame: null
    loss: 0.0
    fanout: 4
    edges: []
  air:
    position_m: null
    resource_blocks: 96
    frequency_blocks: 12
    block_bandwidth_hz: 5760000.0
    slot_us: 100
    max_retx: 2
    max_wait_frames: 100
trace:
  lanes:
  - 0
  kinds: null
