# netsim tune: study tune-authors-n15: the pick on the 20 training episodes
# chosen trial 274: rule: no trial minimises both objectives; smallest sum of min-max-normalised objectives over the Pareto set (12 trials, score 0.8724)
# use: netsim run SCENARIO.yaml --set-file /work/main/runs/verdict/tune/authors-cadic_true/best_train.yaml
protocol.cadic.k0: 0.906788623367141
protocol.cadic.k1: 7.215521008435799
protocol.cadic.thresholds: [120.83554850547051, 269.7365583915868]
