# netsim tune: study tune-paper-n15: the pick on the 20 training episodes
# chosen trial 208: rule: no trial minimises both objectives; smallest sum of min-max-normalised objectives over the Pareto set (3 trials, score 0.6167)
# use: netsim run SCENARIO.yaml --set-file runs/tune-paper-n15-chi-true/best_train.yaml
protocol.cadic.k0: 0.10204844310656952
protocol.cadic.k1: 41.13115917850572
protocol.cadic.thresholds: [196.42266720536486, 261.26307736352516]
