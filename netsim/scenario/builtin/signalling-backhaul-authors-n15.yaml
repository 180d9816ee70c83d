# The authors-code profile at N = 15 (scenarios/authors-n15.yaml) with every signalling
# message (channel reports, allocations, CADIC's parameters) on the parent network's backhaul: a star
# of links from each AP to the parent controller. docs/SIGNALLING.md sweeps its latency and loss.
name: signalling-backhaul-authors-n15
seed: 2024
episodes: 300
frames: 1000
batch: 64
protocols: [ideal, seq_greedy, sisa, sisa_pc, cadic]
deployment:
  n_subnets: 15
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
signalling:
  transport: backhaul
  backhaul: {topology: star, latency_us: 0, loss: 0.0}
