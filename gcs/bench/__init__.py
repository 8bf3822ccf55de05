"""Benchmarks behind `uavgcs bench`: each prints a table and can write its figures as JSON."""
