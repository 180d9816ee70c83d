# netsim tune: study tune-paper-n15-sisa_pc_rt: the pick on the 20 training episodes
# chosen trial 116: rule: minimises both objectives
# use: netsim run SCENARIO.yaml --set-file /work/main/runs/verdict/tune/paper-sisa_pc/best_train.yaml
{protocol.sisa_pc_rt.period_frames: 4, protocol.sisa_pc_rt.sweeps: 4, protocol.sisa_pc_rt.ratio: transmitter}
