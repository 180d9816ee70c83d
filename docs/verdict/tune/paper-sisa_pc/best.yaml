# netsim tune: study tune-paper-n15-sisa_pc_rt: the pick on the validated objectives (failed, mean, max)
# of 136 Pareto trials re-run on 200 episodes of seed 6102 (validation.csv)
# chosen trial 116: rule: minimises both objectives
# the pick on the training episodes alone (trial 116) is in best_train.yaml
# use: netsim run SCENARIO.yaml --set-file /work/main/runs/verdict/tune/paper-sisa_pc/best.yaml
{protocol.sisa_pc_rt.period_frames: 4, protocol.sisa_pc_rt.sweeps: 4, protocol.sisa_pc_rt.ratio: transmitter}
