"""Closed-loop simulation: the exact plant, references, the sampled loop and its results."""
