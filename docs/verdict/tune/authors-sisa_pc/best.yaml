# netsim tune: study tune-authors-n15-sisa_pc_rt: the pick on the validated objectives (failed, mean, max)
# of 206 Pareto trials re-run on 200 episodes of seed 6102 (validation.csv)
# chosen trial 3: rule: minimises both objectives
# the pick on the training episodes alone (trial 3) is in best_train.yaml
# use: netsim run SCENARIO.yaml --set-file /work/main/runs/verdict/tune/authors-sisa_pc/best.yaml
{protocol.sisa_pc_rt.period_frames: 1, protocol.sisa_pc_rt.sweeps: 8, protocol.sisa_pc_rt.ratio: transmitter}
