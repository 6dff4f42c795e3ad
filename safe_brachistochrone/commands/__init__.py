"""Subcommands of ``safe-brachistochrone``: one module each, with ``register(subparsers)``."""
