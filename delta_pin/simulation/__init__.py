"""The sampled closed loop and the plants it advances: settings, plants, the loop, results."""
