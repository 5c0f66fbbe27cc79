"""The classical controllers on one small interface, the episode loop, and the
registry of the benchmark's controllers."""
