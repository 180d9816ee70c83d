# netsim tune: study tune-authors-n15-sisa_pc_rt: the pick on the 20 training episodes
# chosen trial 3: rule: no trial minimises both objectives; smallest sum of min-max-normalised objectives over the Pareto set (206 trials, score 1)
# use: netsim run SCENARIO.yaml --set-file /work/main/runs/verdict/tune/authors-sisa_pc/best_train.yaml
{protocol.sisa_pc_rt.period_frames: 1, protocol.sisa_pc_rt.sweeps: 8, protocol.sisa_pc_rt.ratio: transmitter}
