# netsim tune: study tune-paper-n15-predicted-ack: the pick on the 20 training episodes
# chosen trial 237: rule: no trial minimises both objectives; smallest sum of min-max-normalised objectives over the Pareto set (6 trials, score 0.4904)
# use: netsim run SCENARIO.yaml --set-file runs/tune-paper-n15-predicted-ack/best_train.yaml
protocol.cadic.k0: 0.09086540437210285
protocol.cadic.k1: 56.26437679376351
protocol.cadic.thresholds: [194.5352968327138, 197.32499381862525]
