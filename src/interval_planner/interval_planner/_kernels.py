"""Numba kernels of the planner. Callers validate; these trust their inputs.

Layout conventions (see ``links.LinkGeometry`` and ``planner.Planner``):

- A column is one meridian of the planning grid, in sweep order; rows are latitudes.
- Link slot ``o`` in ``0..2K`` is the row offset ``o - K``: the link from row ``j - (o - K)``
  of column k to row ``j`` of column k + 1 is stored at ``[o, j]`` (indexed by destination
  row, so the inner loops run over contiguous memory).
- Winds of a column are ``w[4, n_rows]``: channel 0 is the north wind to use where the
  link bearing has cos >= 0, 1 where cos < 0; channels 2 and 3 the east wind where sin >= 0
  and sin < 0. A deterministic wind has channel 0 == 1 and 2 == 3; a tailwind bound picks the
  interval ends that maximise or minimise the tailwind (interval arithmetic of eq. 8).
- Ground-speed models: ``PAPER`` is eq. (6), ``TAS + tailwind``; ``TRIANGLE`` is the wind
  triangle, ``tailwind + sqrt(TAS^2 - crosswind^2)``, unflyable where the crosswind reaches
  TAS. ``fast`` says which bound a sweep computes: the fast one takes the smallest |crosswind|
  the intervals allow, the slow one the largest (the tailwind bound is in the channels).
"""

import numpy as np
from numba import njit, prange

#: Predecessor of a node that has none (the origin, or a node not reached).
NO_PRED = -1
#: Ground-speed models.
PAPER, TRIANGLE = 0, 1


@njit(cache=True, nogil=True)
def link_times_column(dist_m, cos_b, sin_b, w_o, w_d, tas_mps, model, fast,
                      out):  # pragma: no cover
    """Times [s] of every link from one column to the next (eqs. 5-6), in float32.

    dist_m, cos_b, sin_b : ndarray [shape=(2K+1, n_rows), float32], in: link length [m], cos
        and sin of the link bearing at its origin.
    w_o, w_d : ndarray [shape=(4, n_rows), float32], in: winds of the origin and destination
        column.
    tas_mps : float, true airspeed [m/s].
    model : int, PAPER or TRIANGLE.
    fast : bool, TRIANGLE only: the fast bound (smallest |crosswind|) or the slow one.
    out : ndarray [shape=(2K+1, n_rows), float32], out: link time [s]; inf where the ground
        speed is <= 0 (unflyable). Slots whose origin row is off the grid are left untouched.

    Every operation is a correctly rounded, monotone float32 operation, so a wind that is
    larger everywhere never gives a longer time: interval bounds stay bounds after rounding.
    """
    n_off, n_rows = dist_m.shape
    fanout = (n_off - 1) // 2
    tas = np.float32(tas_mps)
    zero, half, one = np.float32(0.0), np.float32(0.5), np.float32(1.0)
    inf = np.float32(np.inf)
    fast_mask = np.float32(1.0 if fast else 0.0)
    for o in range(n_off):
        # Slices that start at 0 let LLVM drop negative-index handling and vectorise.
        off = o - fanout
        j0, j1 = max(0, off), min(n_rows, n_rows + off)
        i0, i1 = j0 - off, j1 - off
        dist, cos, sin, t = dist_m[o, j0:j1], cos_b[o, j0:j1], sin_b[o, j0:j1], out[o, j0:j1]
        no_pos, no_neg = w_o[0, i0:i1], w_o[1, i0:i1]
        eo_pos, eo_neg = w_o[2, i0:i1], w_o[3, i0:i1]
        nd_pos, nd_neg = w_d[0, j0:j1], w_d[1, j0:j1]
        ed_pos, ed_neg = w_d[2, j0:j1], w_d[3, j0:j1]
        for q in range(j1 - j0):
            c, s = cos[q], sin[q]
            # Select by multiplying with exact 0/1 masks: branch-free, so it vectorises.
            mc, ms = np.float32(c >= zero), np.float32(s >= zero)
            wn = mc * (no_pos[q] + nd_pos[q]) + (one - mc) * (no_neg[q] + nd_neg[q])
            we = ms * (eo_pos[q] + ed_pos[q]) + (one - ms) * (eo_neg[q] + ed_neg[q])
            tail = half * (c * wn + s * we)
            if model == PAPER:
                ground_mps = tas + tail
                t[q] = dist[q] / ground_mps if ground_mps > zero else inf
                continue
            # Crosswind E cos - N sin: its two interval ends, whatever the channel order.
            e_a = mc * (eo_pos[q] + ed_pos[q]) + (one - mc) * (eo_neg[q] + ed_neg[q])
            e_b = mc * (eo_neg[q] + ed_neg[q]) + (one - mc) * (eo_pos[q] + ed_pos[q])
            n_a = ms * (no_neg[q] + nd_neg[q]) + (one - ms) * (no_pos[q] + nd_pos[q])
            n_b = ms * (no_pos[q] + nd_pos[q]) + (one - ms) * (no_neg[q] + nd_neg[q])
            cw_a = half * (c * e_a - s * n_a)
            cw_b = half * (c * e_b - s * n_b)
            lo, hi = min(cw_a, cw_b), max(cw_a, cw_b)
            straddles = np.float32(lo <= zero and hi >= zero)
            cw_small = (one - straddles) * min(abs(lo), abs(hi))
            cw_large = max(abs(lo), abs(hi))
            cross = fast_mask * cw_small + (one - fast_mask) * cw_large
            rad = tas * tas - cross * cross
            ground_mps = tail + np.sqrt(max(rad, zero))
            t[q] = dist[q] / ground_mps if (rad > zero and ground_mps > zero) else inf


@njit(cache=True, nogil=True)
def relax_column(cost_prev, times, cost_next, pred_next):  # pragma: no cover
    """One Bellman step (step 2): best arrival time at each row of the next column.

    cost_prev : ndarray [shape=(n_rows,)], in: arrival times at column k [s].
    times : ndarray [shape=(2K+1, n_rows)], in: link times from column k [s].
    cost_next : ndarray [shape=(n_rows,)], out: arrival times at column k + 1 [s].
    pred_next : ndarray [shape=(n_rows,)], out: row of column k each came from, or NO_PRED.
    """
    n_off, n_rows = times.shape
    fanout = (n_off - 1) // 2
    cost_next[:] = np.inf
    pred_next[:] = NO_PRED
    for o in range(n_off):
        off = o - fanout
        j0, j1 = max(0, off), min(n_rows, n_rows + off)
        src, t = cost_prev[j0 - off:j1 - off], times[o, j0:j1]
        best, pred = cost_next[j0:j1], pred_next[j0:j1]
        for q in range(j1 - j0):
            cand = src[q] + t[q]
            if cand < best[q]:
                best[q] = cand
                pred[q] = j0 - off + q


@njit(cache=True, nogil=True)
def sweep(dist_m, cos_b, sin_b, wind, tas_mps, model, fast, origin_row, cost,
          pred):  # pragma: no cover
    """Layered Bellman sweep with link times computed column by column (steps 1-2).

    wind : ndarray [shape=(n_cols, 4, n_rows)], in: winds in sweep order.
    cost : ndarray [shape=(n_cols, n_rows)], out: earliest arrival time at each node [s].
    pred : ndarray [shape=(n_cols, n_rows)], out: predecessor row in the previous column.
    """
    times = np.empty(dist_m.shape, dtype=np.float32)
    cost[0, :] = np.inf
    cost[0, origin_row] = 0.0
    pred[0, :] = NO_PRED
    for k in range(wind.shape[0] - 1):
        link_times_column(dist_m, cos_b, sin_b, wind[k], wind[k + 1], tas_mps, model, fast,
                          times)
        relax_column(cost[k], times, cost[k + 1], pred[k + 1])


@njit(cache=True, parallel=True)
def sweep_batch(dist_m, cos_b, sin_b, winds, tas_mps, model, fast, origin_row, cost,
                pred):  # pragma: no cover
    """:func:`sweep` for a batch of winds ``[B, n_cols, 4, n_rows]`` with ``fast[B]``, in
    parallel over B."""
    for b in prange(winds.shape[0]):
        sweep(dist_m, cos_b, sin_b, winds[b], tas_mps, model, fast[b], origin_row, cost[b],
              pred[b])


@njit(cache=True, parallel=True)
def link_time_table(dist_m, cos_b, sin_b, wind, tas_mps, model, fast,
                    out):  # pragma: no cover
    """All link times of a grid: ``out[k]`` is :func:`link_times_column` of columns k, k+1.

    out : ndarray [shape=(n_cols - 1, 2K+1, n_rows)], out; slots off the grid are set to inf.
    """
    out[:] = np.inf
    for k in prange(wind.shape[0] - 1):
        link_times_column(dist_m, cos_b, sin_b, wind[k], wind[k + 1], tas_mps, model, fast,
                          out[k])


@njit(cache=True, nogil=True)
def sweep_table(times, origin_row, cost, pred):  # pragma: no cover
    """Layered Bellman sweep over precomputed link times ``[n_cols - 1, 2K+1, n_rows]``.

    Equal, to the last bit, to :func:`sweep` with the table from :func:`link_time_table`.
    """
    cost[0, :] = np.inf
    cost[0, origin_row] = 0.0
    pred[0, :] = NO_PRED
    for k in range(times.shape[0]):
        relax_column(cost[k], times[k], cost[k + 1], pred[k + 1])


@njit(cache=True, parallel=True)
def shepard_apply(field, row_cell, col_cell, weights, out):  # pragma: no cover
    """Interpolate a coarse field to the fine grid with precomputed Shepard weights.

    field : ndarray [shape=(n_lat, n_lon)], in: coarse values.
    row_cell : ndarray [shape=(n_rows,)], in: coarse row below each fine row.
    col_cell : ndarray [shape=(n_cols,)], in: coarse column west of each fine column.
    weights : ndarray [shape=(n_cols, n_rows, 4)], in: weights of the cell corners
        (row, col), (row + 1, col), (row, col + 1), (row + 1, col + 1).
    out : ndarray [shape=(n_cols, n_rows)], out.
    """
    for c in prange(col_cell.size):
        jc = col_cell[c]
        for r in range(row_cell.size):
            ic = row_cell[r]
            w = weights[c, r]
            out[c, r] = (w[0] * field[ic, jc] + w[1] * field[ic + 1, jc]
                         + w[2] * field[ic, jc + 1] + w[3] * field[ic + 1, jc + 1])
