"""Benchmarks: one evaluator, pure metrics, statistics, the suite, reports and the perf figures."""
