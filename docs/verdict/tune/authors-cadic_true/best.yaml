# netsim tune: study tune-authors-n15: the pick on the validated objectives (failed, mean, max)
# of 12 Pareto trials re-run on 200 episodes of seed 6102 (validation.csv)
# chosen trial 292: rule: no trial minimises both objectives; smallest sum of min-max-normalised objectives over the Pareto set (2 trials, score 1)
# the pick on the training episodes alone (trial 274) is in best_train.yaml
# use: netsim run SCENARIO.yaml --set-file /work/main/runs/verdict/tune/authors-cadic_true/best.yaml
protocol.cadic.k0: 0.9148676209422316
protocol.cadic.k1: 10.810836922809868
protocol.cadic.thresholds: [118.18845539461087, 265.7017524091909]
