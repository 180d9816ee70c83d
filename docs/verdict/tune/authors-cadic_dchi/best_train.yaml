# netsim tune: study tune-authors-n15-cadic_dchi: the pick on the 20 training episodes
# chosen trial 194: rule: minimises both objectives
# use: netsim run SCENARIO.yaml --set-file /work/main/runs/verdict/tune/authors-cadic_dchi/best_train.yaml
protocol.cadic_dchi.k0: 0.8093309562694274
protocol.cadic_dchi.k1: 6.7794285554527765
protocol.cadic_dchi.thresholds: [177.35429245349837, 194.84770991064872]
