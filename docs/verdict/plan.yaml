# The pre-registered plan of docs/VERDICT.md in machine-readable form (read by netsim/analysis/paper/verdict.py).
# Committed with VERDICT.md before any run of the study; a change after the first result is a
# deviation and is recorded in VERDICT.md's "Deviations" with its date.
seed: 6200                  # evaluation episodes; never used by a tuning or a validation
tuning: {train_seed: 6101, validate_seed: 6102, trials: 400, episodes: 20, validate: 200,
         objectives: [failed, mean, max], at: {n_subnets: 15, transport: ideal, min_ap_distance_m: 0}}
comparator: sisa
reference: ideal
# arm name -> its protocol in the runs; deployable: counted in the headline family
arms:
  ideal: {protocol: ideal, tuned: false, deployable: false}
  sisa: {protocol: sisa, tuned: true, deployable: false}
  sisa_pc: {protocol: sisa_pc_rt, tuned: true, deployable: false}   # its own section (netsim/protocols/variants/verdict_arms.py)
  seq_greedy: {protocol: seq_greedy, tuned: true, deployable: false}
  cadic_true: {protocol: cadic_rt, tuned: true, deployable: false, chi: "true"}
  cadic_predicted: {protocol: cadic_pred_rt, tuned: true, deployable: true, chi: predicted}
  cadic_predicted_ack: {protocol: cadic_ack_rt, tuned: true, deployable: true, chi: predicted_ack}
  cadic_dchi: {protocol: cadic_dchi, tuned: true, deployable: true}
  pair_guard: {protocol: pair_guard, tuned: true, deployable: true}
profiles: [paper, authors]   # scenarios/<profile>-n<N>.yaml
n_subnets: [15, 20]
min_ap_distance_m: [0, 4]
# transport name -> overrides applied to every signalling kind
transports:
  ideal: {signalling.transport: ideal}
  backhaul-1ms: {signalling.transport: backhaul, signalling.backhaul.topology: star, signalling.backhaul.latency_us: 1000}
  backhaul-10ms: {signalling.transport: backhaul, signalling.backhaul.topology: star, signalling.backhaul.latency_us: 10000}
  backhaul-loss1: {signalling.transport: backhaul, signalling.backhaul.topology: star, signalling.backhaul.loss: 0.01}
  backhaul-loss5: {signalling.transport: backhaul, signalling.backhaul.topology: star, signalling.backhaul.loss: 0.05}
  air: {signalling.transport: air}
episodes: 2000
headline:
  episodes: 9000
  n_subnets: [15]
  min_ap_distance_m: [0]
  transports: [ideal, backhaul-1ms, air]
confidence: 0.95
secondary_max_failed: 0.01   # the 99% cost is compared only where both arms fail fewer than 1%
failure_timing: {close_pair_m: 2.0, cascade_frames: 100, window_frames: 100}
