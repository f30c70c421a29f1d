"""Numba kernels of the fuel-flow table (:mod:`interval_planner.aircraft` validates and calls).

The table is OpenAP's fuel flow on a uniform grid of (mass, TAS, altitude); a kernel gets the
grid as three arrays, which a sweep passes on unchanged:

``ff_kgps`` : ndarray [shape=(n_mass, n_tas, n_alt)], in
    fuel flow at the nodes [kg/s].
``lo`` : ndarray [shape=(3,)], in
    the first node of each axis: mass [kg], TAS [m/s], altitude [m].
``step`` : ndarray [shape=(3,)], in
    the spacing of each axis, same units.

A point outside the grid gives NaN: the kernels never extrapolate. The public functions check
their inputs against the grid first, so that a NaN never reaches a comparison in a sweep.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ['burn_rk4', 'fuel_flow_kgps']


@njit(cache=True)
def _cell(x, lo, step, n):  # pragma: no cover - jitted
    """Index of the cell below ``x`` and the fraction in it, or (-1, 0) outside the axis.

    The axis' ends are inside, with 1e-9 of a cell to spare for the rounding of
    ``(x - lo) / step`` at the last node.
    """
    u = (x - lo) / step
    if not (u >= -1e-9 and u <= n - 1 + 1e-9):  # also NaN
        return -1, 0.0
    u = min(max(u, 0.0), n - 1.0)
    i = min(int(u), n - 2)
    return i, u - i


@njit(cache=True)
def fuel_flow_kgps(ff_kgps, lo, step, mass_kg, tas_mps, alt_m):  # pragma: no cover - jitted
    """Trilinear interpolation of the table at one point [kg/s]; NaN outside the grid.

    Parameters
    ----------
    ff_kgps, lo, step : ndarray
        The table (module docstring).
    mass_kg, tas_mps, alt_m : float
        Mass [kg], true airspeed [m/s], pressure altitude [m].
    """
    n_m, n_v, n_h = ff_kgps.shape
    i, a = _cell(mass_kg, lo[0], step[0], n_m)
    j, b = _cell(tas_mps, lo[1], step[1], n_v)
    k, c = _cell(alt_m, lo[2], step[2], n_h)
    if i < 0 or j < 0 or k < 0:
        return np.nan
    c00 = ff_kgps[i, j, k] * (1.0 - a) + ff_kgps[i + 1, j, k] * a
    c10 = ff_kgps[i, j + 1, k] * (1.0 - a) + ff_kgps[i + 1, j + 1, k] * a
    c01 = ff_kgps[i, j, k + 1] * (1.0 - a) + ff_kgps[i + 1, j, k + 1] * a
    c11 = ff_kgps[i, j + 1, k + 1] * (1.0 - a) + ff_kgps[i + 1, j + 1, k + 1] * a
    c0 = c00 * (1.0 - b) + c10 * b
    c1 = c01 * (1.0 - b) + c11 * b
    return c0 * (1.0 - c) + c1 * c


@njit(cache=True)
def burn_rk4(ff_kgps, lo, step, leg_times_s, leg_tas_mps, leg_alt_m, initial_mass_kg,
             substeps, leg_fuel_kg):  # pragma: no cover - jitted
    """Fuel of each leg with the mass falling as it burns: dm/dt = -ff(m, TAS, alt).

    Each leg flies at constant TAS and altitude, so within it the mass obeys an autonomous
    one-dimensional equation, integrated with ``substeps`` classical Runge-Kutta steps.

    Parameters
    ----------
    ff_kgps, lo, step : ndarray
        The table (module docstring).
    leg_times_s, leg_tas_mps, leg_alt_m : ndarray [shape=(n_legs,)], in
        Duration [s], TAS [m/s] and pressure altitude [m] of each leg.
    initial_mass_kg : float
        Mass at the start of the first leg [kg].
    substeps : int
        Runge-Kutta steps per leg (>= 1).
    leg_fuel_kg : ndarray [shape=(n_legs,)], out
        Fuel burnt on each leg [kg]; NaN from the first leg that leaves the grid on.

    Returns
    -------
    int
        The index of the first leg that left the grid (its mass below the table's lowest,
        for instance), or -1 when every leg stayed inside.
    """
    m = initial_mass_kg
    for leg in range(leg_times_s.shape[0]):
        v = leg_tas_mps[leg]
        h = leg_alt_m[leg]
        dt = leg_times_s[leg] / substeps
        m_start = m
        for _ in range(substeps):
            k1 = fuel_flow_kgps(ff_kgps, lo, step, m, v, h)
            k2 = fuel_flow_kgps(ff_kgps, lo, step, m - 0.5 * dt * k1, v, h)
            k3 = fuel_flow_kgps(ff_kgps, lo, step, m - 0.5 * dt * k2, v, h)
            k4 = fuel_flow_kgps(ff_kgps, lo, step, m - dt * k3, v, h)
            m = m - dt * (k1 + 2.0 * k2 + 2.0 * k3 + k4) / 6.0
        if not np.isfinite(m):
            leg_fuel_kg[leg:] = np.nan
            return leg
        leg_fuel_kg[leg] = m_start - m
    return -1
