"""Simulation: guidance (path-following errors, LOS references), the batched vehicle
simulator and the episode rules."""
