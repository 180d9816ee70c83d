# netsim tune: study tune-authors-n15: the pick on the validated objectives (failed, mean, max)
# of 4 Pareto trials re-run on 200 episodes of seed 6102 (validation.csv)
# chosen trial 133: rule: minimises both objectives
# the pick on the training episodes alone (trial 302) is in best_train.yaml
# use: netsim run SCENARIO.yaml --set-file /work/main/runs/verdict/tune/authors-cadic_predicted_ack/best.yaml
protocol.cadic.k0: 0.07434869075703146
protocol.cadic.k1: 24.5472796181169
protocol.cadic.thresholds: [41.69423909159397, 153.6491182486356]
