# netsim tune: study tune-paper-n15: the pick on the validated objectives (mean, max)
# of 3 Pareto trials re-run on 200 episodes of seed 2025 (validation.csv)
# chosen trial 339: rule: minimises both objectives
# the pick on the training episodes alone (trial 208) is in best_train.yaml
# use: netsim run SCENARIO.yaml --set-file runs/tune-paper-n15-chi-true/best.yaml
protocol.cadic.k0: 0.07134076655601049
protocol.cadic.k1: 52.65273287102896
protocol.cadic.thresholds: [195.84170670408145, 285.88196281804466]
