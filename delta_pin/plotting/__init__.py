"""Figures. Plotting only reads results; it never computes dynamics."""

import matplotlib

matplotlib.use("Agg")  # no display needed; figures are written to files
