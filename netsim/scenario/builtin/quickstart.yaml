# A quick look at every protocol on the paper-text physics at N = 15 (64 episodes of 1 s).
name: quickstart
seed: 1
episodes: 64
frames: 1000
batch: 32
protocols: [ideal, fp, random, seq_greedy, sisa, sisa_pc, cadic, cadic_m]
deployment:
  n_subnets: 15
