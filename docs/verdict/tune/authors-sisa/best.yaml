# netsim tune: study tune-authors-n15-sisa: the pick on the validated objectives (failed, mean, max)
# of 270 Pareto trials re-run on 200 episodes of seed 6102 (validation.csv)
# chosen trial 27: rule: minimises both objectives
# the pick on the training episodes alone (trial 246) is in best_train.yaml
# use: netsim run SCENARIO.yaml --set-file /work/main/runs/verdict/tune/authors-sisa/best.yaml
{protocol.sisa.period_frames: 3, protocol.sisa.sweeps: 1, protocol.sisa.ratio: transmitter}
