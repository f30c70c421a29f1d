"""Interval quantification of ensemble winds (grey eq. 7, min/max hull)."""

from grey_quant.quantify import (
    GREY_C_DEFAULT,
    QUANTIFIERS,
    QuantError,
    WindIntervals,
    grey_interval,
    hull_interval,
    quantify,
)
from grey_quant.series import IntervalSeries, quantify_series

__all__ = ['GREY_C_DEFAULT', 'QUANTIFIERS', 'IntervalSeries', 'QuantError', 'WindIntervals',
           'grey_interval', 'hull_interval', 'quantify', 'quantify_series']
