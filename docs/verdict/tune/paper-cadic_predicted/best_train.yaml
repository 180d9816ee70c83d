# netsim tune: study tune-paper-n15: the pick on the 20 training episodes
# chosen trial 19: rule: no trial minimises both objectives; smallest sum of min-max-normalised objectives over the Pareto set (3 trials, score 1)
# use: netsim run SCENARIO.yaml --set-file /work/main/runs/verdict/tune/paper-cadic_predicted/best_train.yaml
protocol.cadic.k0: 0.6935945409148699
protocol.cadic.k1: 15.644186438209928
protocol.cadic.thresholds: [107.56366029825276, 256.12708724104533]
