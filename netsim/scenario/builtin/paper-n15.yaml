# The paper's settings (Table "Simulation parameters") on the physics of the paper's text
# (docs/MODEL.md §1–§6): stochastic LOS, LOS/NLOS shadowing, Rayleigh fading, per-block success draws,
# CADIC evaluates the true plant cost chi, as the paper's Algorithm 1 does (deployable estimators are
# their own axis: --set protocol.cadic.chi=predicted or predicted_ack). CADIC parameters tuned at N = 15.
name: paper-n15
seed: 2024
episodes: 9000
frames: 1000
batch: 256
protocols: [ideal, fp, random, seq_greedy, sisa, sisa_pc, cadic, cadic_m]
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
  cadic: {k0: 0.49, k1: 16, thresholds: [100, 186], chi: "true", min_power_dbm: -25}
  sisa: {period_frames: 10, sweeps: 10, ratio: victim, power_control_frames: period}
  seq_greedy: {period_frames: 10, interference: per_subband}
