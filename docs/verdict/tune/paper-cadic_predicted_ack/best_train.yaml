# netsim tune: study tune-paper-n15: the pick on the 20 training episodes
# chosen trial 379: rule: no trial minimises both objectives; smallest sum of min-max-normalised objectives over the Pareto set (5 trials, score 1)
# use: netsim run SCENARIO.yaml --set-file /work/main/runs/verdict/tune/paper-cadic_predicted_ack/best_train.yaml
protocol.cadic.k0: 0.12993139374706442
protocol.cadic.k1: 26.423969228672497
protocol.cadic.thresholds: [161.52638006943363, 252.38299624177822]
