"""Benchmarks run as scripts (``python -m bench.convert_bench``); they measure and print."""
