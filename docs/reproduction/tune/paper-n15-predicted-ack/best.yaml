# netsim tune: study tune-paper-n15-predicted-ack: the pick on the validated objectives (mean, max)
# of 6 Pareto trials re-run on 200 episodes of seed 2025 (validation.csv)
# chosen trial 237: rule: minimises both objectives
# the pick on the training episodes alone (trial 237) is in best_train.yaml
# use: netsim run SCENARIO.yaml --set-file runs/tune-paper-n15-predicted-ack/best.yaml
protocol.cadic.k0: 0.09086540437210285
protocol.cadic.k1: 56.26437679376351
protocol.cadic.thresholds: [194.5352968327138, 197.32499381862525]
