"""Benchmarks and device comparisons: scripts that print figures and keep records in results/."""
