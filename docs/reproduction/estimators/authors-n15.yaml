# CADIC re-tuned on the authors' profile (N = 15) beside the paper's parameters, one run:
#   netsim run scenarios/authors-n15.yaml --plugin netsim/protocols/variants/cadic_variants.py --set-file docs/reproduction/estimators/authors-n15.yaml \
#     --protocols ideal,sisa,cadic,cadic_m,cadic_rt
# cadic_rt: the pick of the round-1 400 x 20 study on this profile (docs/reproduction/tune/authors-n15/best.yaml).
protocol.cadic_rt.chi: "true"
protocol.cadic_rt.k0: 0.8816613324006757
protocol.cadic_rt.k1: 11.844119733246135
protocol.cadic_rt.thresholds: [188.69918514951965, 191.49859772629912]
