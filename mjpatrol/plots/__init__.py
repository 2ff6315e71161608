"""Plots (matplotlib, Agg backend): pictures of plans and measurements, saved where asked."""
