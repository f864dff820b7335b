"""Continuation: pseudo-arclength stepping along steady and periodic branches, stability, bifurcations."""
