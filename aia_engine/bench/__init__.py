"""Benchmarks: measured figures with medians over repeated runs (never run as timed tests)."""
