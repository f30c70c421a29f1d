"""Exceptions raised by grey_quant."""

__all__ = ['QuantError']


class QuantError(ValueError):
    """Bad input to a quantifier (too few members, a bad coefficient, an unknown method)."""
