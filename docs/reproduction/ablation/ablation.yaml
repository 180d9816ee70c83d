a: authors-n15
b: paper-n15
seed: 2024
components:
  los:
    channel.los:
      a: median
      b: stochastic
    channel.clutter_density:
      a: 0.2
      b: 0.35
    channel.pl_floor_los_1m:
      a: true
      b: false
  shadowing:
    channel.shadowing:
      a: shared
      b: correlated
  fading:
    channel.fading:
      a: db_ar1
      b: rayleigh_ar1
  mobility:
    deployment.mobility:
      a: centre_drift
      b: rrwp
  success:
    radio.success:
      a: per_packet
      b: per_block
  retransmission:
    radio.retransmission:
      a: true
      b: false
  dl_interference:
    radio.dl_interference:
      a: ul_active
      b: delivered_ul
  chi:
    protocol.cadic.chi:
      a: 'true'
      b: predicted
  sisa_ratio:
    protocol.sisa.ratio:
      a: transmitter
      b: victim
  sisa_pc_frames:
    protocol.sisa.power_control_frames:
      a: first
      b: period
  sisa_pc_noise:
    protocol.sisa.pc_noise:
      a: unsplit
      b: split
  seq_greedy_interference:
    protocol.seq_greedy.interference:
      a: wideband
      b: per_subband
variants:
- baseline
- los
- shadowing
- fading
- mobility
- success
- retransmission
- dl_interference
- chi
- sisa_ratio
- sisa_pc_frames
- sisa_pc_noise
- seq_greedy_interference
- all
