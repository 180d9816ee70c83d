# netsim tune: study tune-authors-n15-seq_greedy: the pick on the validated objectives (failed, mean, max)
# of 1 Pareto trials re-run on 200 episodes of seed 6102 (validation.csv)
# chosen trial 55: rule: minimises both objectives
# the pick on the training episodes alone (trial 55) is in best_train.yaml
# use: netsim run SCENARIO.yaml --set-file /work/main/runs/verdict/tune/authors-seq_greedy/best.yaml
{protocol.seq_greedy.period_frames: 35}
