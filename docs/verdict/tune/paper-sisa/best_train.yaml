# netsim tune: study tune-paper-n15-sisa: the pick on the 20 training episodes
# chosen trial 125: rule: no trial minimises both objectives; smallest sum of min-max-normalised objectives over the Pareto set (220 trials, score 1)
# use: netsim run SCENARIO.yaml --set-file /work/main/runs/verdict/tune/paper-sisa/best_train.yaml
{protocol.sisa.period_frames: 3, protocol.sisa.sweeps: 3, protocol.sisa.ratio: transmitter}
