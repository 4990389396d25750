"""Motion: the motion database and its file, the generator (timed phones -> face motion), the stream."""
