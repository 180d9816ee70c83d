# netsim tune: study tune-paper-n15: the pick on the 20 training episodes
# chosen trial 195: rule: no trial minimises both objectives; smallest sum of min-max-normalised objectives over the Pareto set (4 trials, score 0.2874)
# use: netsim run SCENARIO.yaml --set-file /work/main/runs/verdict/tune/paper-cadic_true/best_train.yaml
protocol.cadic.k0: 0.07268895878313085
protocol.cadic.k1: 53.6161260549165
protocol.cadic.thresholds: [195.75431813642635, 198.47081927955728]
