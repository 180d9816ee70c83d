# The tuned sections of docs/VERDICT.md's arms, paper profile: each arm's validated pick
# (docs/verdict/tune/paper-<arm>/best.yaml) under the section the arm runs with
# (docs/verdict/plan.yaml). Written by docs/verdict/assemble.py.
protocol.sisa.period_frames: 3
protocol.sisa.sweeps: 3
protocol.sisa.ratio: transmitter
protocol.sisa_pc_rt.period_frames: 4
protocol.sisa_pc_rt.sweeps: 4
protocol.sisa_pc_rt.ratio: transmitter
protocol.seq_greedy.period_frames: 9
protocol.cadic_rt.chi: 'true'
protocol.cadic_rt.k0: 0.055006757899454646
protocol.cadic_rt.k1: 60.47790225049181
protocol.cadic_rt.thresholds: [190.16440832470485, 197.14394469894435]
protocol.cadic_pred_rt.chi: predicted
protocol.cadic_pred_rt.k0: 0.03970963607176408
protocol.cadic_pred_rt.k1: 51.629307310887015
protocol.cadic_pred_rt.thresholds: [146.90636773269702, 291.1310074447701]
protocol.cadic_ack_rt.chi: predicted_ack
protocol.cadic_ack_rt.k0: 0.12993139374706442
protocol.cadic_ack_rt.k1: 26.423969228672497
protocol.cadic_ack_rt.thresholds: [161.52638006943363, 252.38299624177822]
protocol.cadic_dchi.k0: 0.10707683617413036
protocol.cadic_dchi.k1: 28.513725217666043
protocol.cadic_dchi.thresholds: [178.00126701708155, 189.77403723357983]
protocol.pair_guard.k0: 0.11206062122754426
protocol.pair_guard.k1: 33.01908258519717
protocol.pair_guard.thresholds: [166.2845486756513, 248.73225587855094]
protocol.pair_guard.guard_dbm: -94.95489564922272
protocol.pair_guard.leave_probability: 0.715638093869997
