# netsim tune: study tune-authors-n15-pair_guard: the pick on the validated objectives (failed, mean, max)
# of 3 Pareto trials re-run on 200 episodes of seed 6102 (validation.csv)
# chosen trial 17: rule: no trial minimises both objectives; smallest sum of min-max-normalised objectives over the Pareto set (2 trials, score 1)
# the pick on the training episodes alone (trial 96) is in best_train.yaml
# use: netsim run SCENARIO.yaml --set-file /work/main/runs/verdict/tune/authors-pair_guard/best.yaml
protocol.pair_guard.k0: 0.21434925314311182
protocol.pair_guard.k1: 26.130596393723483
protocol.pair_guard.thresholds: [70.78545795712537, 121.80563324903645]
protocol.pair_guard.guard_dbm: -81.1505227749374
protocol.pair_guard.leave_probability: 0.6683524074407604
