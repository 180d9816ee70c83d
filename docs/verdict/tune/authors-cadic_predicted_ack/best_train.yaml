# netsim tune: study tune-authors-n15: the pick on the 20 training episodes
# chosen trial 302: rule: no trial minimises both objectives; smallest sum of min-max-normalised objectives over the Pareto set (4 trials, score 0.596)
# use: netsim run SCENARIO.yaml --set-file /work/main/runs/verdict/tune/authors-cadic_predicted_ack/best_train.yaml
protocol.cadic.k0: 0.07361847240861111
protocol.cadic.k1: 35.626196062852664
protocol.cadic.thresholds: [41.847893545912925, 83.64977357328222]
