# The tuned sections of docs/VERDICT.md's arms, authors profile: each arm's validated pick
# (docs/verdict/tune/authors-<arm>/best.yaml) under the section the arm runs with
# (docs/verdict/plan.yaml). Written by docs/verdict/assemble.py.
protocol.sisa.period_frames: 3
protocol.sisa.sweeps: 1
protocol.sisa.ratio: transmitter
protocol.sisa_pc_rt.period_frames: 1
protocol.sisa_pc_rt.sweeps: 8
protocol.sisa_pc_rt.ratio: transmitter
protocol.seq_greedy.period_frames: 35
protocol.cadic_rt.chi: 'true'
protocol.cadic_rt.k0: 0.9148676209422316
protocol.cadic_rt.k1: 10.810836922809868
protocol.cadic_rt.thresholds: [118.18845539461087, 265.7017524091909]
protocol.cadic_pred_rt.chi: predicted
protocol.cadic_pred_rt.k0: 0.07554902722611509
protocol.cadic_pred_rt.k1: 13.978985528918553
protocol.cadic_pred_rt.thresholds: [168.88932356002783, 184.3788836691048]
protocol.cadic_ack_rt.chi: predicted_ack
protocol.cadic_ack_rt.k0: 0.07434869075703146
protocol.cadic_ack_rt.k1: 24.5472796181169
protocol.cadic_ack_rt.thresholds: [41.69423909159397, 153.6491182486356]
protocol.cadic_dchi.k0: 0.8093309562694274
protocol.cadic_dchi.k1: 6.7794285554527765
protocol.cadic_dchi.thresholds: [177.35429245349837, 194.84770991064872]
protocol.pair_guard.k0: 0.21434925314311182
protocol.pair_guard.k1: 26.130596393723483
protocol.pair_guard.thresholds: [70.78545795712537, 121.80563324903645]
protocol.pair_guard.guard_dbm: -81.1505227749374
protocol.pair_guard.leave_probability: 0.6683524074407604
