# lowest mean cost of tune/authors-n20 (trial 380)
protocol.cadic.k0: 0.8375356651467307
protocol.cadic.k1: 4.705944883091899
protocol.cadic.thresholds: [66.75229538185324, 260.3738689234073]
