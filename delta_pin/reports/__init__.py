"""Documents and figures: they only read results, never compute dynamics."""
