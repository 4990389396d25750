"""Building a motion database from recordings of one speaker: capture, alignment, PCA, assembly."""
