"""The errors of :mod:`ros_common.bag`."""

from __future__ import annotations


class BagError(Exception):
    """A bag that cannot be written, read or recovered; the message names the file."""


class TypeRefused(BagError):
    """A message type outside :data:`ALLOWED_PACKAGES` (or not a type name at all)."""
