"""Plots of results (matplotlib, Agg backend, PNG files)."""

from rotorlab.viz.plots import plot_attitude, plot_position, plot_thrust, write_plots

__all__ = ["plot_attitude", "plot_position", "plot_thrust", "write_plots"]
