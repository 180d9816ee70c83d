# The paper-text profile at N = 15 (scenarios/paper-n15.yaml) with every signalling
# message on the air: the parent cell on its own carrier, its controller at the hall's centre, a
# pool of resource blocks per frame shared by the reports and the allocations (docs/MODEL.md §8.1).
# docs/SIGNALLING.md runs it at N = 10, 15 and 20.
name: signalling-air-paper-n15
seed: 2024
episodes: 300
frames: 1000
batch: 64
protocols: [ideal, seq_greedy, sisa, sisa_pc, cadic]
deployment:
  n_subnets: 15
  mobility: rrwp
channel:
  clutter_density: 0.35
  los: stochastic
  shadowing: correlated
  fading: rayleigh_ar1
radio:
  success: per_block
  retransmission: false
  dl_interference: delivered_ul
protocol:
  cadic: {k0: 0.49, k1: 16, thresholds: [100, 186], chi: predicted, min_power_dbm: -25}
  sisa: {period_frames: 10, sweeps: 10, ratio: victim, power_control_frames: period}
  seq_greedy: {period_frames: 10, interference: per_subband}
signalling:
  transport: air
