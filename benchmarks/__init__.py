"""AVSN benchmarks (installed as ``avsn.benchmarks``): figures, not tests. docs/benchmarks.md."""
