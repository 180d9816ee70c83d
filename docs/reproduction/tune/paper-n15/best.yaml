# netsim tune: study tune-paper-n15 (journal file /work/reproduce-full/out/tune/paper-n15/study.journal), 400 finished trials,
# protocol cadic, 20 episodes of seed 2024, objectives: mean and max cost
# chosen trial 375: rule: no trial minimises both objectives; smallest sum of min-max-normalised objectives over the Pareto set (8 trials, score 0.7424)
# trial 375: mean cost 8.64756, max cost 25.9599, mean log10 cost 0.890358, max log10 cost 1.4143
# use: netsim run SCENARIO.yaml --set-file /work/reproduce-full/out/tune/paper-n15/best.yaml
protocol.cadic.k0: 0.10328853088881196
protocol.cadic.k1: 50.27234658197784
protocol.cadic.thresholds: [169.83136339204447, 222.56591299984348]
