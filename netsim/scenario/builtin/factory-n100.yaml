# Factory hall at the paper's density (15 subnetworks per 900 m^2; docs/MODEL.md §2, §5.7):
# N = 100, side = sqrt(N * 900 / 15) = 77.46 m, waypoints inset by the 2 m subnetwork radius as in paper-n15.
# Otherwise the paper's physics (paper-n15.yaml), with the sparse interference at -20 dB (channel.sparse.floor_db).
name: factory-n100
seed: 2024
episodes: 512
frames: 1000
batch: 64
protocols: [ideal, fp, random, seq_greedy, sisa, sisa_pc, cadic, cadic_m]
deployment:
  n_subnets: 100
  factory_size_m: 77.4597
  waypoint_range_m: [2.0, 75.4597]
  mobility: rrwp
channel:
  clutter_density: 0.35
  los: stochastic
  shadowing: correlated
  fading: rayleigh_ar1
  source: sparse
  sparse: {floor_db: -20, refresh_frames: 10}
radio:
  success: per_block
  retransmission: false
  dl_interference: delivered_ul
protocol:
  cadic: {k0: 0.49, k1: 16, thresholds: [100, 186], chi: predicted, min_power_dbm: -25}
  sisa: {period_frames: 10, sweeps: 10, ratio: victim, power_control_frames: period}
  seq_greedy: {period_frames: 10, interference: per_subband}
