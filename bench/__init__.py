"""Benchmarks and load tools for the WMR Trajectory Lab (run from the repository root as `python -m bench.<tool>`)."""
