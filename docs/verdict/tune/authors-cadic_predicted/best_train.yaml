# netsim tune: study tune-authors-n15: the pick on the 20 training episodes
# chosen trial 9: rule: no trial minimises both objectives; smallest sum of min-max-normalised objectives over the Pareto set (2 trials, score 1)
# use: netsim run SCENARIO.yaml --set-file /work/main/runs/verdict/tune/authors-cadic_predicted/best_train.yaml
protocol.cadic.k0: 0.2835184968354798
protocol.cadic.k1: 20.189042330926288
protocol.cadic.thresholds: [158.31387335827105, 298.02430283333865]
