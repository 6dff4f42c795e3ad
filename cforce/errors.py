"""The exceptions of :mod:`cforce`: one hierarchy, rooted at :class:`CForceError`."""

from __future__ import annotations


class CForceError(Exception):
    """Base class of every error raised by :mod:`cforce`."""


class InvalidInputError(CForceError, ValueError):
    """An argument has the wrong shape, type or value; the message names it."""


class CacheError(CForceError):
    """An on-disk cache (atlas file) is stale, corrupt or of another format."""


class ModelError(CForceError):
    """A robot or scene description is missing, broken or physically out of range."""
