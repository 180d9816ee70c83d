"""Figures: the plot helpers, a run's figures, message sequence charts, deployment maps."""
