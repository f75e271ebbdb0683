"""Benchmarks behind `python -m fsai.bench`, each stage against its baseline."""
