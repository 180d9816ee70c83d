# lowest mean cost of tune/authors-n15 (trial 172)
protocol.cadic.k0: 0.96501992380155
protocol.cadic.k1: 5.384933483907955
protocol.cadic.thresholds: [138.31882773207423, 286.1292918957551]
