"""Subcommands of ``cforce``: one module each, with ``register(subparsers)``."""
