# netsim tune: study tune-paper-n15-pair_guard: the pick on the 20 training episodes
# chosen trial 309: rule: no trial minimises both objectives; smallest sum of min-max-normalised objectives over the Pareto set (4 trials, score 0.01381)
# use: netsim run SCENARIO.yaml --set-file /work/main/runs/verdict/tune/paper-pair_guard/best_train.yaml
protocol.pair_guard.k0: 0.09329235203434685
protocol.pair_guard.k1: 34.58440430925471
protocol.pair_guard.thresholds: [180.9299263241805, 237.04032065110707]
protocol.pair_guard.guard_dbm: -92.73479451084322
protocol.pair_guard.leave_probability: 0.7739916228269781
