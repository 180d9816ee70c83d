# netsim tune: study tune-paper-n15: the pick on the validated objectives (failed, mean, max)
# of 3 Pareto trials re-run on 200 episodes of seed 6102 (validation.csv)
# chosen trial 211: rule: minimises both objectives
# the pick on the training episodes alone (trial 19) is in best_train.yaml
# use: netsim run SCENARIO.yaml --set-file /work/main/runs/verdict/tune/paper-cadic_predicted/best.yaml
protocol.cadic.k0: 0.03970963607176408
protocol.cadic.k1: 51.629307310887015
protocol.cadic.thresholds: [146.90636773269702, 291.1310074447701]
