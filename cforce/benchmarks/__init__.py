"""Benchmarks of ``cforce bench``: one module each, with ``run(quick=False) -> dict``."""
