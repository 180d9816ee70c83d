# netsim tune: study tune-authors-n15-sisa: the pick on the 20 training episodes
# chosen trial 246: rule: no trial minimises both objectives; smallest sum of min-max-normalised objectives over the Pareto set (270 trials, score 0.2331)
# use: netsim run SCENARIO.yaml --set-file /work/main/runs/verdict/tune/authors-sisa/best_train.yaml
{protocol.sisa.period_frames: 2, protocol.sisa.sweeps: 2, protocol.sisa.ratio: transmitter}
