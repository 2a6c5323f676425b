"""Simulations and studies: a whole warehouse, the paper's experiments."""
