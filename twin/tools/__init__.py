"""I/O: files in and out of the estimation core."""
