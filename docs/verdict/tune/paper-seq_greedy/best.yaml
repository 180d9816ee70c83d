# netsim tune: study tune-paper-n15-seq_greedy: the pick on the validated objectives (failed, mean, max)
# of 111 Pareto trials re-run on 200 episodes of seed 6102 (validation.csv)
# chosen trial 0: rule: minimises both objectives
# the pick on the training episodes alone (trial 66) is in best_train.yaml
# use: netsim run SCENARIO.yaml --set-file /work/main/runs/verdict/tune/paper-seq_greedy/best.yaml
{protocol.seq_greedy.period_frames: 9}
