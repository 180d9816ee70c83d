# The CADIC variants of REPRODUCTION's estimator columns on the paper-text physics (N = 15), one run:
#   netsim run scenarios/paper-n15.yaml --plugin netsim/protocols/variants/cadic_variants.py --set-file docs/reproduction/estimators/paper-n15.yaml \
#     --protocols ideal,sisa,cadic,cadic_m,cadic_rt,cadic_pred,cadic_pred_rt,cadic_ack,cadic_ack_rt
# cadic / cadic_m: the scenario's section (the paper's parameters, chi true).
# *_rt: the pick of the 400 x 20 study with that estimator (docs/reproduction/tune/): chi true and
# predicted_ack validated on 200 episodes of seed 2025; predicted from the round-1 study, unvalidated.
protocol.cadic_rt.chi: "true"
protocol.cadic_rt.k0: 0.07134076655601049
protocol.cadic_rt.k1: 52.65273287102896
protocol.cadic_rt.thresholds: [195.84170670408145, 285.88196281804466]
protocol.cadic_pred.chi: predicted
protocol.cadic_pred_rt.chi: predicted
protocol.cadic_pred_rt.k0: 0.10328853088881196
protocol.cadic_pred_rt.k1: 50.27234658197784
protocol.cadic_pred_rt.thresholds: [169.83136339204447, 222.56591299984348]
protocol.cadic_ack.chi: predicted_ack
protocol.cadic_ack_rt.chi: predicted_ack
protocol.cadic_ack_rt.k0: 0.09086540437210285
protocol.cadic_ack_rt.k1: 56.26437679376351
protocol.cadic_ack_rt.thresholds: [194.5352968327138, 197.32499381862525]
