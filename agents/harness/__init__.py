"""The evaluation harness: policies on identical seeded episodes, metrics, statistics, reports, results files and
the benchmark (also on Ray workers). Imports no training code."""
