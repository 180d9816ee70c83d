# netsim tune: study tune-paper-n15: the pick on the validated objectives (failed, mean, max)
# of 5 Pareto trials re-run on 200 episodes of seed 6102 (validation.csv)
# chosen trial 379: rule: minimises both objectives
# the pick on the training episodes alone (trial 379) is in best_train.yaml
# use: netsim run SCENARIO.yaml --set-file /work/main/runs/verdict/tune/paper-cadic_predicted_ack/best.yaml
protocol.cadic.k0: 0.12993139374706442
protocol.cadic.k1: 26.423969228672497
protocol.cadic.thresholds: [161.52638006943363, 252.38299624177822]
