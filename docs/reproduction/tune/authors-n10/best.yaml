# netsim tune: study tune-authors-n10 (journal file /work/reproduce-full/out/tune/authors-n10/study.journal), 400 finished trials,
# protocol cadic, 20 episodes of seed 2024, objectives: mean and max cost
# chosen trial 393: rule: no trial minimises both objectives; smallest sum of min-max-normalised objectives over the Pareto set (9 trials, score 0.8139)
# trial 393: mean cost 6.58835, max cost 14.9919, mean log10 cost 0.766233, max log10 cost 1.17586
# use: netsim run SCENARIO.yaml --set-file /work/reproduce-full/out/tune/authors-n10/best.yaml
protocol.cadic.k0: 0.03780435045410482
protocol.cadic.k1: 20.67525791759205
protocol.cadic.thresholds: [24.720642998701877, 168.89894500060765]
