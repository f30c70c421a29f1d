"""Interval quantification of ensemble winds: a registry of quantifiers (grey eq. 7, hull)."""

from grey_quant.quantify import (
    DEFAULT_QUANTIFIER,
    GREY_C_DEFAULT,
    GREY_C_RANGE,
    QUANTIFIERS,
    REGISTRY,
    QuantError,
    Quantifier,
    QuantParameter,
    WindIntervals,
    grey_interval,
    hull_interval,
    quantifier,
    quantifier_help,
    quantifier_parameters,
    quantify,
    quantify_stack,
)

__all__ = ['DEFAULT_QUANTIFIER', 'GREY_C_DEFAULT', 'GREY_C_RANGE', 'QUANTIFIERS', 'REGISTRY',
           'QuantError', 'QuantParameter', 'Quantifier', 'WindIntervals',
           'grey_interval', 'hull_interval', 'quantifier', 'quantifier_help',
           'quantifier_parameters', 'quantify', 'quantify_stack']
