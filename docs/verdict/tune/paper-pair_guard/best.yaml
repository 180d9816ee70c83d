# netsim tune: study tune-paper-n15-pair_guard: the pick on the validated objectives (failed, mean, max)
# of 4 Pareto trials re-run on 200 episodes of seed 6102 (validation.csv)
# chosen trial 246: rule: minimises both objectives
# the pick on the training episodes alone (trial 309) is in best_train.yaml
# use: netsim run SCENARIO.yaml --set-file /work/main/runs/verdict/tune/paper-pair_guard/best.yaml
protocol.pair_guard.k0: 0.11206062122754426
protocol.pair_guard.k1: 33.01908258519717
protocol.pair_guard.thresholds: [166.2845486756513, 248.73225587855094]
protocol.pair_guard.guard_dbm: -94.95489564922272
protocol.pair_guard.leave_probability: 0.715638093869997
