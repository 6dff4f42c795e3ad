"""Benchmarks of ``safe-brachistochrone bench``: one module each, with ``run(quick=False) -> dict``."""
