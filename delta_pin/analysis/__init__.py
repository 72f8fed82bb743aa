"""What is measured on runs and logs: metrics, the ground-truth zeta validator, derivatives."""
