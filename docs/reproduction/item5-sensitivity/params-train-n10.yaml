# lowest mean cost of tune/authors-n10 (trial 0)
protocol.cadic.k0: 0.9715550713684199
protocol.cadic.k1: 8.745012568683642
protocol.cadic.thresholds: [49.451139461326825, 163.4647974035661]
