"""Conversion constants, once for the project: SI inside, aviation units at the edges.

Each is a multiplier from the unit in its name to SI (``value_kt * MPS_PER_KT`` is m/s).
"""

__all__ = ['M_PER_FT', 'M_PER_NM', 'MPS_PER_KT']

#: Nautical mile -> metres (exact, by definition).
M_PER_NM = 1852.0
#: Knot -> m/s (one nautical mile per hour).
MPS_PER_KT = M_PER_NM / 3600.0
#: Foot -> metres (exact, international foot).
M_PER_FT = 0.3048
