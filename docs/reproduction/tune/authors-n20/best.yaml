# netsim tune: study tune-authors-n20 (journal file /work/reproduce-full/out/tune/authors-n20/study.journal), 400 finished trials,
# protocol cadic, 20 episodes of seed 2024, objectives: mean and max cost
# chosen trial 398: rule: no trial minimises both objectives; smallest sum of min-max-normalised objectives over the Pareto set (8 trials, score 0.2694)
# trial 398: mean cost 6.66319, max cost 16.416, mean log10 cost 0.765027, max log10 cost 1.21527
# use: netsim run SCENARIO.yaml --set-file /work/reproduce-full/out/tune/authors-n20/best.yaml
protocol.cadic.k0: 0.8610812470445922
protocol.cadic.k1: 5.877946407867408
protocol.cadic.thresholds: [66.38176677658946, 258.8843368246629]
