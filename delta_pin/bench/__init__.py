"""Benchmarks against the physical limit and against MuJoCo (``delta-pin bench``).

Needs the ``bench`` extra (MuJoCo) for the MuJoCo figures.
"""
