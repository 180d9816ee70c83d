# netsim tune: study tune-paper-n15-sisa: the pick on the validated objectives (failed, mean, max)
# of 220 Pareto trials re-run on 200 episodes of seed 6102 (validation.csv)
# chosen trial 125: rule: no trial minimises both objectives; smallest sum of min-max-normalised objectives over the Pareto set (106 trials, score 1)
# the pick on the training episodes alone (trial 125) is in best_train.yaml
# use: netsim run SCENARIO.yaml --set-file /work/main/runs/verdict/tune/paper-sisa/best.yaml
{protocol.sisa.period_frames: 3, protocol.sisa.sweeps: 3, protocol.sisa.ratio: transmitter}
