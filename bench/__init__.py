"""Benchmarks and load tools for the WMR Trajectory Lab (see issue 4)."""
