"""Attractors of initial-value problems: classification of settled states, sweeps, edge tracking."""
