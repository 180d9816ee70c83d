# netsim tune: study tune-paper-n15-seq_greedy: the pick on the 20 training episodes
# chosen trial 66: rule: no trial minimises both objectives; smallest sum of min-max-normalised objectives over the Pareto set (111 trials, score 1)
# use: netsim run SCENARIO.yaml --set-file /work/main/runs/verdict/tune/paper-seq_greedy/best_train.yaml
{protocol.seq_greedy.period_frames: 25}
