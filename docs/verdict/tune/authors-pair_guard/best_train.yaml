# netsim tune: study tune-authors-n15-pair_guard: the pick on the 20 training episodes
# chosen trial 96: rule: no trial minimises both objectives; smallest sum of min-max-normalised objectives over the Pareto set (3 trials, score 0.5375)
# use: netsim run SCENARIO.yaml --set-file /work/main/runs/verdict/tune/authors-pair_guard/best_train.yaml
protocol.pair_guard.k0: 0.11524169642181192
protocol.pair_guard.k1: 54.76508850035701
protocol.pair_guard.thresholds: [140.61056280249565, 167.18203250203297]
protocol.pair_guard.guard_dbm: -67.42527756793031
protocol.pair_guard.leave_probability: 0.38610823277826556
