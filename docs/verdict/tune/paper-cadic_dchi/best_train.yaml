# netsim tune: study tune-paper-n15-cadic_dchi: the pick on the 20 training episodes
# chosen trial 195: rule: minimises both objectives
# use: netsim run SCENARIO.yaml --set-file /work/main/runs/verdict/tune/paper-cadic_dchi/best_train.yaml
protocol.cadic_dchi.k0: 0.10707683617413036
protocol.cadic_dchi.k1: 28.513725217666043
protocol.cadic_dchi.thresholds: [178.00126701708155, 189.77403723357983]
