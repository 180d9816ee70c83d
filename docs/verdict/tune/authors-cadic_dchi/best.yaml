# netsim tune: study tune-authors-n15-cadic_dchi: the pick on the validated objectives (failed, mean, max)
# of 1 Pareto trials re-run on 200 episodes of seed 6102 (validation.csv)
# chosen trial 194: rule: minimises both objectives
# the pick on the training episodes alone (trial 194) is in best_train.yaml
# use: netsim run SCENARIO.yaml --set-file /work/main/runs/verdict/tune/authors-cadic_dchi/best.yaml
protocol.cadic_dchi.k0: 0.8093309562694274
protocol.cadic_dchi.k1: 6.7794285554527765
protocol.cadic_dchi.thresholds: [177.35429245349837, 194.84770991064872]
