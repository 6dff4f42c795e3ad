"""Benchmarks of ``safe-brachistochrone bench``.

One module each, with ``run(quick=False) -> dict``.
"""
