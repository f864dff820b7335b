"""Drivers: the workflows of fila as plain calls that return results (an orbit with its multipliers, an
IVP's start), between the algorithms below and the command line above, which only asks."""
