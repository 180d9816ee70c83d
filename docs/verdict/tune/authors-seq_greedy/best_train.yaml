# netsim tune: study tune-authors-n15-seq_greedy: the pick on the 20 training episodes
# chosen trial 55: rule: minimises both objectives
# use: netsim run SCENARIO.yaml --set-file /work/main/runs/verdict/tune/authors-seq_greedy/best_train.yaml
{protocol.seq_greedy.period_frames: 35}
