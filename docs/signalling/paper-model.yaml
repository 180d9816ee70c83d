# The paper's model of the protocols, the model docs/SIGNALLING.md's runs were made with (before issue
# #22): per-gain reports, a parent that allocates when a period's reports are in, CADIC's PARAMS sent
# once with P_max on every sub-band without them, a missed reference signal's power removed. Off the
# ideal transport the deployed behaviour is now the default (docs/MODEL.md §7.2, §7.3, §7.5); pass this
# file with --set-file to reproduce those runs.
protocol.sisa.reports: per_gain
protocol.sisa.allocate: on_reports
protocol.sisa.gain_bits: full
protocol.cadic.params_delivery: once
protocol.cadic.without_params: full_power
signalling.ref_missed: removed
