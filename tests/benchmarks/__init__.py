"""Tests of benchmarks/ scripts and of the reference data they make."""
