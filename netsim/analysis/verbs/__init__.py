"""What each verb prints and draws, one module per verb (report, plot, charts for trace/map, view,
listing for list, and the tables of ablate, sweep, capacity)."""
