# The authors'-code profile (docs/MODEL.md §11): the paper's parameters with every modelling choice of
# the authors' published simulator switched on, to reproduce the published evaluation. The paper-text
# physics is scenarios/paper-n10.yaml; `netsim ablate` switches between the two one choice at a time.
name: authors-n10
seed: 2024
episodes: 9000
frames: 1000
batch: 256
protocols: [ideal, fp, random, seq_greedy, sisa, sisa_pc, cadic, cadic_m]
deployment:
  n_subnets: 10
  mobility: centre_drift          # head for the centre, clamp to [2, 26], new heading
channel:
  clutter_density: 0.2            # r = 0.2 and a deterministic (median) LOS state
  los: median
  pl_floor_los_1m: true           # path loss at least PL_LOS(1 m)
  shadowing: shared               # one sigma for all links
  sigma_shared_db: 3.38
  fading: db_ar1                  # AR(1) term in the dB domain, loss + 2|h| dB
radio:
  success: per_packet             # one uniform per packet against the worst block
  retransmission: true            # a failed sample is resent until delivered or replaced
  dl_interference: ul_active      # every UL-active subnetwork also transmits in the DL slot
protocol:
  cadic: {k0: 0.49, k1: 16, thresholds: [100, 186], chi: "true", min_power_dbm: -25}
  sisa: {period_frames: 10, sweeps: 10, ratio: transmitter, power_control_frames: first, pc_noise: unsplit}
  seq_greedy: {period_frames: 10, interference: wideband}
