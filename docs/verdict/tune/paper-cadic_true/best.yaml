# netsim tune: study tune-paper-n15: the pick on the validated objectives (failed, mean, max)
# of 4 Pareto trials re-run on 200 episodes of seed 6102 (validation.csv)
# chosen trial 283: rule: minimises both objectives
# the pick on the training episodes alone (trial 195) is in best_train.yaml
# use: netsim run SCENARIO.yaml --set-file /work/main/runs/verdict/tune/paper-cadic_true/best.yaml
protocol.cadic.k0: 0.055006757899454646
protocol.cadic.k1: 60.47790225049181
protocol.cadic.thresholds: [190.16440832470485, 197.14394469894435]
