"""Analysis: reads result files, runs nothing. The toolkit (stats, tails, tables, overhead, protocol
facts), figures/, each verb's tables and figures (verbs/) and the paper's items (paper/)."""
