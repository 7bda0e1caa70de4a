"""Benchmarks: one script per benchmark (`python -m benchmarks.<name>`), writing results/benchmarks/<name>.{md,json}."""
