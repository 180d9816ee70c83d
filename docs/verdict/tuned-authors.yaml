# The tuned sections of docs/VERDICT.md's arms, authors profile: each arm's validated pick
# (docs/verdict/tune/authors-<arm>/best.yaml) under the section the arm runs with
# (docs/verdict/plan.yaml). Written by docs/verdict/assemble.py.
# Not tuned yet: sisa, sisa_pc, seq_greedy, cadic_dchi, pair_guard.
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
