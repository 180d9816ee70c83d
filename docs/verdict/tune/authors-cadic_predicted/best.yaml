# netsim tune: study tune-authors-n15: the pick on the validated objectives (failed, mean, max)
# of 2 Pareto trials re-run on 200 episodes of seed 6102 (validation.csv)
# chosen trial 168: rule: minimises both objectives
# the pick on the training episodes alone (trial 9) is in best_train.yaml
# use: netsim run SCENARIO.yaml --set-file /work/main/runs/verdict/tune/authors-cadic_predicted/best.yaml
protocol.cadic.k0: 0.07554902722611509
protocol.cadic.k1: 13.978985528918553
protocol.cadic.thresholds: [168.88932356002783, 184.3788836691048]
