"""Numba kernels of the 3-D layered sweep (:mod:`interval_planner.vertical`). Callers
validate; these trust their inputs. Every kernel releases the GIL.

Layout: a state is (sweep column k, row j, level l); level 0 is the lowest. The tables are
``cost[L, n_cols, n_rows]`` [s or the objective's unit], ``pred_row[L, n_cols, n_rows]`` and
``pred_move[L, n_cols, n_rows]``: a node reached from level ``l_src``, ``s`` columns back,
holds ``pred_move = l_src * LEVEL_CODE + s`` (NO_PRED where not reached). Link costs of a
block of columns are ``costs[L, n_block, F, n_rows]`` float32, by destination row as in
:mod:`interval_planner._kernels`: the cost of family f's link into row j of the block's
column, flown at level l.

A link from level ``l_src`` to level ``l != l_src`` costs the mean of the two levels' costs
of that link plus ``change_penalty``; one that keeps its level costs that level's cost,
added exactly as the 2-D sweep adds it (``_kernels.relax_family``), so one level gives the
2-D sweep to the bit.
"""

import numpy as np
from numba import njit

from interval_planner._kernels import _ensure_steps, family_times, relax_family

#: Multiplier of the source level in ``pred_move`` (spans are 1..16).
LEVEL_CODE = 32
NO_PRED = -1


@njit(cache=True, nogil=True)
def init_tables(cost, pred_row, pred_move, origin_row, start):  # pragma: no cover
    """Step 1: cost inf, no predecessors; 0 at the origin at each level with ``start[l]``."""
    cost[:, :, :] = np.inf
    pred_row[:, :, :] = NO_PRED
    pred_move[:, :, :] = NO_PRED
    for lev in range(start.size):
        if start[lev]:
            cost[lev, 0, origin_row] = 0.0


@njit(cache=True, nogil=True)
def static_costs(dist_m, cos_b, sin_b, span, offset, wind, k0, k1, tas_mps, model, fast,
                 out):  # pragma: no cover
    """Link times [s] into sweep columns ``k0 .. k1 - 1`` at every level, frozen winds.

    wind : ndarray [shape=(L, n_cols, 4, n_rows), float32], in: each level's winds in
        sweep order (``Planner.sweep_winds`` with one bound per level).
    out : ndarray [shape=(L, 1, >= k1 - k0, F, n_rows), float32], out:
        ``_kernels.family_times`` of each level and family; slots whose origin is off the
        grid are left as they are (never read).
    """
    for lev in range(wind.shape[0]):
        for k in range(max(k0, 1), k1):
            for f in range(span.size):
                s = span[f]
                if s <= k:
                    family_times(dist_m[f], cos_b[f], sin_b[f], offset[f], wind[lev, k - s],
                                 wind[lev, k], tas_mps, model, fast, out[lev, 0, k - k0, f])


@njit(cache=True, nogil=True)
def relax_block(cost, k0, k1, costs, span, offset, usable, reach_lo, reach_hi, max_up,
                max_down, change_penalty, pred_row, pred_move):  # pragma: no cover
    """Step 2 for sweep columns ``k0 .. k1 - 1`` (those before k0 final): every link into
    them, at every usable level, keeping or changing level.

    costs : ndarray [shape=(L, n_pair, >= k1 - k0, F, n_rows), float32], in: link costs
        (module docstring).
    usable : ndarray [shape=(L,), bool], in: levels that may be flown (allowed, below the
        ceiling); others stay unreached.
    reach_lo, reach_hi : ndarray [shape=(L, F, n_rows), int], in: the lowest and highest
        level a link of family f into row j may end at from level l_src.
    max_up, max_down : int, in: the largest level change up and down over all links.
    change_penalty : float, in: added to every link that changes level.
    cost, pred_row, pred_move : in/out, see the module docstring.

    For each destination level and family: first the links that keep the level (exactly
    as the 2-D sweep), then those from the other levels in reach, lowest first. Ties keep
    the first found.
    """
    n_lev, n_rows = cost.shape[0], cost.shape[2]
    timed = costs.shape[1] > 1
    own = max_down if timed else 0  # the pair index of the link flown at its own level
    half = 0.5
    for k in range(max(k0, 1), k1):
        kb = k - k0
        for lev in range(n_lev):
            if not usable[lev]:
                continue
            best, row, came = cost[lev, k], pred_row[lev, k], pred_move[lev, k]
            for f in range(span.size):
                s = span[f]
                if s > k:
                    continue
                off = offset[f]
                relax_family(cost[lev, k - s], costs[lev, own, kb, f], off,
                             lev * LEVEL_CODE + s, best, row, came)
                lo, hi = max(0, lev - max_up), min(n_lev - 1, lev + max_down)
                j0, j1 = max(0, off), min(n_rows, n_rows + off)
                for src in range(lo, hi + 1):
                    if src == lev or not usable[src]:
                        continue
                    c_src, t_src = cost[src, k - s], costs[src, own, kb, f]
                    t_dst = (costs[src, own + lev - src, kb, f] if timed
                             else costs[lev, 0, kb, f])
                    r_lo, r_hi = reach_lo[src, f], reach_hi[src, f]
                    code = src * LEVEL_CODE + s
                    for j in range(j0, j1):
                        if r_lo[j] <= lev <= r_hi[j]:
                            cand = c_src[j - off] + (half * (np.float64(t_src[j])
                                                             + np.float64(t_dst[j]))
                                                     + change_penalty)
                            if cand < best[j]:
                                best[j] = cand
                                row[j] = j - off
                                came[j] = code


@njit(cache=True, nogil=True)
def _step_of(t, step_s):  # pragma: no cover
    """(step, weight of the next step) of a time as ``_kernels.sweep_time`` finds them:
    step -1 where not reached; the last step held past its time."""
    n_steps = step_s.size
    if not t < np.inf:
        return -1, np.float32(0.0)
    if n_steps == 1 or t >= step_s[n_steps - 1]:
        return n_steps - 1, np.float32(0.0)
    st = 0
    while st < n_steps - 2 and t >= step_s[st + 1]:
        st += 1
    return st, np.float32(min(max((t - step_s[st]) / (step_s[st + 1] - step_s[st]), 0.0),
                              1.0))


@njit(cache=True, nogil=True)
def timed_costs(k, cost, dist_m, cos_b, sin_b, span, offset, coarse, chan, east_sign,
                cell_start, cell_row, col_cell, weights, cols, step_s, tas_mps, model, fast,
                max_down, fine, have, w_at, keep, take, step_row, w_d, out):  # pragma: no cover
    """Link times [s] into sweep column k in time: a link's wind, at both its ends, is the
    wind at the time it leaves its origin node (the cost there, final for the columns
    before k), linearly between the forecast steps, as ``_kernels.sweep_time`` takes it.

    coarse, chan [L, n_steps, 4], east_sign, cell_start, cell_row, col_cell, weights, cols,
    step_s : as for ``_kernels.sweep_time``, one channel set per level.
    max_down : int, in: the pair index of a link flown at its own level.
    fine [n_slots, L, n_steps + 1, 4, n_rows], have [n_slots, L, n_steps] : the ring of
        columns' fine winds per step (slot n_steps stays 0), in/out; n_slots = max span + 1.
    w_at [n_slots, L, n_pair, 4, n_rows] : the winds of level ``l_src + d`` at each ring
        column's nodes at the times over the nodes of level ``l_src``; keep, take,
        step_row [n_slots, L, n_rows] : those times' steps and weights; in/out.
    w_d [4, n_rows] : scratch. out [L, n_pair, 1, F, n_rows] : out (module docstring).

    Called for k = 1, 2, ... in order; it first makes column k - 1 final in the ring. The
    winds are the float32 numbers of ``_kernels.sweep_time``: one level gives its times.
    """
    n_slots, n_lev, n_steps = fine.shape[0], fine.shape[1], step_s.size
    n_pair, n_rows = out.shape[1], dist_m.shape[1]
    one = np.float32(1.0)
    if k == 1:
        have[:, :, :] = False
    # Column k - 1 is final: each row's step and weight at each level, then the winds of
    # the levels in reach at those times.
    p = k - 1
    sp = p % n_slots
    low, high = n_steps, -1
    for src in range(n_lev):
        for i in range(n_rows):
            st, a = _step_of(cost[src, p, i], step_s)
            step_row[sp, src, i] = st
            take[sp, src, i], keep[sp, src, i] = a, one - a
            if st >= 0:
                low, high = min(low, st), max(high, st)
    jc, w_col = col_cell[cols[p]], weights[cols[p]]
    for lev in range(n_lev):
        _ensure_steps(fine[sp, lev], have[sp, lev], low, min(high + 1, n_steps - 1), coarse,
                      chan[lev], east_sign, cell_start, cell_row, jc, w_col)
    for src in range(n_lev):
        for d in range(n_pair):
            lev = src + d - max_down
            if 0 <= lev < n_lev:
                fp = fine[sp, lev]
                for i in range(n_rows):
                    st = step_row[sp, src, i]
                    if st >= 0:
                        kp, tk = keep[sp, src, i], take[sp, src, i]
                        for ch in range(4):
                            w_at[sp, src, d, ch, i] = kp * fp[st, ch, i] + tk * fp[st + 1, ch, i]
    # Column k: the steps its links leave at, then each link's time.
    sl = k % n_slots
    have[sl, :, :] = False
    first, last = n_steps, -1
    for s in range(1, min(n_slots - 1, k) + 1):
        src_slot = (k - s) % n_slots
        for src in range(n_lev):
            for i in range(n_rows):
                st = step_row[src_slot, src, i]
                if st >= 0:
                    first, last = min(first, st), max(last, min(st + 1, n_steps - 1))
    jc, w_col = col_cell[cols[k]], weights[cols[k]]
    for lev in range(n_lev):
        _ensure_steps(fine[sl, lev], have[sl, lev], first, last, coarse, chan[lev],
                      east_sign, cell_start, cell_row, jc, w_col)
    for src in range(n_lev):
        for d in range(n_pair):
            lev = src + d - max_down
            if not 0 <= lev < n_lev:
                continue
            fk = fine[sl, lev]
            for f in range(span.size):
                s, off = span[f], offset[f]
                if s > k:
                    continue
                ss = (k - s) % n_slots
                j0, j1 = max(0, off), min(n_rows, n_rows + off)
                for j in range(j0, j1):
                    i = j - off
                    st = step_row[ss, src, i]
                    if st >= 0:
                        kp, tk = keep[ss, src, i], take[ss, src, i]
                        for ch in range(4):
                            w_d[ch, j] = kp * fk[st, ch, j] + tk * fk[st + 1, ch, j]
                family_times(dist_m[f], cos_b[f], sin_b[f], off, w_at[ss, src, d], w_d,
                             tas_mps, model, fast, out[src, d, 0, f])
