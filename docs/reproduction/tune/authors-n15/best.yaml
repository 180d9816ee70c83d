# netsim tune: study tune-authors-n15 (journal file /work/reproduce-full/out/tune/authors-n15/study.journal), 400 finished trials,
# protocol cadic, 20 episodes of seed 2024, objectives: mean and max cost
# chosen trial 350: rule: no trial minimises both objectives; smallest sum of min-max-normalised objectives over the Pareto set (15 trials, score 0.9273)
# trial 350: mean cost 7.78259, max cost 16.7511, mean log10 cost 0.849721, max log10 cost 1.22404
# use: netsim run SCENARIO.yaml --set-file /work/reproduce-full/out/tune/authors-n15/best.yaml
protocol.cadic.k0: 0.8816613324006757
protocol.cadic.k1: 11.844119733246135
protocol.cadic.thresholds: [188.69918514951965, 191.49859772629912]
