"""Benchmark suites behind `mtlmilp bench` (stand-alone scripts live in `benchmarks/`)."""
