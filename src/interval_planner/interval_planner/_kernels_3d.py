"""Numba kernels of the 3-D layered sweep (:mod:`interval_planner.vertical`). Callers
validate; these trust their inputs. Every kernel releases the GIL.

Layout: a state is (sweep column k, row j, level l); level 0 is the lowest. The tables are
``cost[L, n_cols, n_rows]`` [s, or the objective's unit] and ``pred[L, n_cols, n_rows]``:
the link family f (into row j, flown at level l) of the cheapest link into each node
(NO_PRED where not reached). Link costs are ``costs[L, n_block, F, W]`` float32 by
destination row, as in :mod:`interval_planner._kernels`: family f's link into row j of the
block's column b (sweep column k), flown at level l, in slot ``j - base[k]`` (``base`` zeros
and W = n_rows: whole rows; a bounded sweep keeps only the rows its windows can reach, so
that a block's costs stay in cache: half the relaxation's time).

The level change (the simplification of ``docs/method.md``): a link into level l may
leave its origin node from level l, or from a level within its reach below or above,
changing level there at ``change_penalty``; the link is then flown at level l. Per link
(family f into row j), ``from_below[l, f, j]`` levels just below l and ``from_above[l, f,
j]`` just above it may change to l. So a link into level l leaves at the *departure*
``dep[l, f, j] = min(cost of the origin at l, min over the levels in reach of their cost
+ change_penalty)``, and costs ``dep + costs``: one candidate per (level, family, row), as
many as the 2-D sweep has per level. Without a level in reach the departure is the
origin's cost, so one level gives the 2-D sweep to the bit. In time the departure is the
time the link is flown from (FIFO: the earliest departure arrives first).

The hot loops keep only the cheapest cost and its family (branch-free, so that LLVM
vectorises them); which level a node's link left from is found again, for the nodes of the
backtracked path only, from the final costs of its origin (``departure_level``: the same
rule, so the same choice to the bit).
"""

import numpy as np
from numba import njit

from interval_planner._kernels import PAPER, _ensure_steps, family_rows, paper_ground_mps

#: The SHA-256 of ``_kernels.py``, whose functions these kernels compile in. numba keys a
#: cached kernel on its own file alone, so a change there must change this file too, or a
#: filled cache would keep running the old code (tests/test_kernel_cache.py checks it).
KERNELS_SOURCE_SHA256 = '715c83d4b416f7404d65d43ddf162483ee2135e1f88eaf682ebbe84c2b911703'

NO_PRED = -1

#: ``merged_costs``' margin under the least link cost (relative).
MERGED_UNDER = 1e-6


@njit(cache=True, nogil=True)
def init_tables(cost, pred, origin_row, start):  # pragma: no cover
    """Step 1: cost inf, no predecessors; 0 at the origin at each level with ``start[l]``."""
    cost[:, :, :] = np.inf
    pred[:, :, :] = NO_PRED
    for lev in range(start.size):
        if start[lev]:
            cost[lev, 0, origin_row] = 0.0


@njit(cache=True, nogil=True, inline='always')
def _window(off, lo, hi, n_rows):  # pragma: no cover
    """The destination rows ``j0 .. j1 - 1`` of a family of row offset ``off`` whose links
    leave the origin rows ``lo .. hi - 1`` and land on the grid."""
    return max(0, off, lo + off), min(n_rows, n_rows + off, hi + off)


@njit(cache=True, nogil=True)
def static_costs(dist_m, cos_b, sin_b, span, offset, wind, k0, k1, tas_mps, model, fast,
                 lo, hi, base, scale, rate, out):  # pragma: no cover
    """Link times [s] into sweep columns ``k0 .. k1 - 1`` at every level, frozen winds;
    with ``scale`` each times its rate ``rate[l, k, f]`` as ``scale_costs`` does it, while
    the row is in cache (the fuel and cost hooks).

    tas_mps : ndarray [shape=(L,), float64], in: each level's true airspeed [m/s].

    wind : ndarray [shape=(L, n_cols, 4, n_rows), float32], in: each level's winds in
        sweep order (``Planner.sweep_winds`` with one bound per level).
    lo, hi : ndarray [shape=(n_cols,), int], in: only the links out of the origin rows
        ``lo[k] .. hi[k] - 1`` of each column k are computed (``settle_column``).
    base : ndarray [shape=(n_cols,), int], in: row j of column k in slot ``j - base[k]``.
    out : ndarray [shape=(L, >= k1 - k0, F, W), float32], out:
        ``_kernels.family_times`` of each level and family; slots whose origin is off the
        grid or outside its window are left as they are (never read).
    """
    n_rows = dist_m.shape[1]
    zero, inf = np.float32(0.0), np.float32(np.inf)
    scratch = np.empty(n_rows, np.float32)
    for lev in range(wind.shape[0]):
        tas = np.float32(tas_mps[lev])
        for k in range(max(k0, 1), k1):
            b = base[k]
            for f in range(span.size):
                s, off = span[f], offset[f]
                if s > k:
                    continue
                j0, j1 = _window(off, lo[k - s], hi[k - s], n_rows)
                if j1 <= j0:
                    continue
                row = out[lev, k - k0, f, j0 - b:j1 - b]
                r = rate[lev, k, f] if scale else 1.0  # (times 1.0: the float32 time)
                if model == PAPER:  # family_rows' loop, fused: half the time of a call
                    d, cs, sn = dist_m[f, j0:j1], cos_b[f, j0:j1], sin_b[f, j0:j1]
                    no_pos, no_neg, eo_pos, eo_neg, nd_pos, nd_neg, ed_pos, ed_neg = \
                        _wind_rows(wind[lev, k - s], wind[lev, k], j0 - off, j0, j1 - j0)
                    for q in range(j1 - j0):
                        ground_mps = paper_ground_mps(tas, cs[q], sn[q], no_pos[q], no_neg[q],
                                                      nd_pos[q], nd_neg[q], eo_pos[q],
                                                      eo_neg[q], ed_pos[q], ed_neg[q])
                        t = d[q] / ground_mps if ground_mps > zero else inf
                        row[q] = np.float32(np.float64(t) * r)
                    continue
                family_rows(dist_m[f], cos_b[f], sin_b[f], off, wind[lev, k - s],
                            wind[lev, k], tas_mps[lev], model, fast, j0, j1, scratch)
                for q in range(j1 - j0):
                    row[q] = np.float32(np.float64(scratch[j0 + q]) * r)


@njit(cache=True, nogil=True, inline='always')
def _wind_rows(w_o, w_d, i0, j0, n):  # pragma: no cover
    """The eight wind rows of a window of n links (``family_rows``' names): the origin
    column's ``w_o[4, n_rows]`` from row i0, the destination's ``w_d`` from row j0."""
    return (w_o[0, i0:i0 + n], w_o[1, i0:i0 + n], w_o[2, i0:i0 + n], w_o[3, i0:i0 + n],
            w_d[0, j0:j0 + n], w_d[1, j0:j0 + n], w_d[2, j0:j0 + n], w_d[3, j0:j0 + n])


@njit(cache=True, nogil=True)
def near_costs(cost, k, usable, lo, hi, near):  # pragma: no cover
    """The cheapest of the u nearest usable levels below and above each level, at every
    node of the columns 1..S back from sweep column k (the rows of their windows ``lo ..
    hi - 1``).

    near : ndarray [shape=(S, L, 2, U + 1, n_rows), float64], out: side 0 below, 1 above;
        u = 0 holds inf (no change); U is the largest reach.
    """
    n_lev = cost.shape[0]
    for s in range(1, min(near.shape[0], k) + 1):
        c = cost[:, k - s]
        i0, i1 = lo[k - s], hi[k - s]
        for lev in range(n_lev):
            for side in range(2):
                step = -1 if side == 0 else 1
                acc = near[s - 1, lev, side]
                acc[0, i0:i1] = np.inf
                for u in range(1, near.shape[3]):
                    src = lev + step * u
                    prev, now = acc[u - 1, i0:i1], acc[u, i0:i1]
                    if 0 <= src < n_lev and usable[src]:
                        cs = c[src, i0:i1]
                        for i in range(i1 - i0):
                            now[i] = cs[i] if cs[i] < prev[i] else prev[i]
                    else:
                        now[:] = prev


@njit(cache=True, nogil=True)
def settle_column(cost, pred, k, prune, go, limit, lo, hi):  # pragma: no cover
    """Column k is final: with ``prune``, drop its nodes that cannot lie on a path of cost
    ``limit`` or less (``cost + go > limit``, or ``go`` inf; ``go[L or 1, n_cols, n_rows]``
    a lower bound of each node's cost to the destination, one level for all of them: cost
    inf, no predecessor), so that the nodes kept have a finite ``go``; then its window, the
    rows with a finite cost at some level, into ``lo[k] .. hi[k] - 1`` (0 .. 0 if none)."""
    n_lev, n_rows = cost.shape[0], cost.shape[2]
    a, b = n_rows, 0
    for lev in range(n_lev):
        c = cost[lev, k]
        if prune:
            g, p = go[min(lev, go.shape[0] - 1), k], pred[lev, k]
            for j in range(n_rows):
                # (a node that cannot reach the destination goes, whatever the limit)
                drop = g[j] == np.inf or not c[j] + g[j] <= limit
                c[j] = np.inf if drop else c[j]
                p[j] = NO_PRED if drop else p[j]
        j = 0
        while j < n_rows and c[j] == np.inf:
            j += 1
        if j < n_rows:
            a = min(a, j)
            j = n_rows
            while c[j - 1] == np.inf:
                j -= 1
            b = max(b, j)
    lo[k], hi[k] = (a, b) if a < b else (0, 0)


@njit(cache=True, nogil=True)
def departures(cost, k, span, offset, usable, run_ptr, runs, change_penalty, lo, hi, near,
               dep):  # pragma: no cover
    """The departure of every link into sweep column k (module docstring), for link costs
    that depend on it.

    run_ptr, runs : the runs of rows with one reach, see ``relax_block``.
    lo, hi : the columns' windows, see ``settle_column``.
    near : scratch, see ``near_costs``.
    dep : ndarray [shape=(L, F, n_rows), float64], out: by destination row; inf where the
        origin is outside its column's window (rows whose origin is off the grid
        untouched).
    """
    n_lev, n_fam, n_rows = cost.shape[0], span.size, cost.shape[2]
    near_costs(cost, k, usable, lo, hi, near)
    for lev in range(n_lev):
        if not usable[lev]:
            continue
        for f in range(n_fam):
            s, off = span[f], offset[f]
            if s > k:
                continue
            w0, w1 = lo[k - s] + off, hi[k - s] + off
            dep[lev, f, max(0, off):max(0, min(w0, n_rows))] = np.inf
            dep[lev, f, min(n_rows, max(w1, 0)):min(n_rows, n_rows + off)] = np.inf
            for r in range(run_ptr[lev * n_fam + f], run_ptr[lev * n_fam + f + 1]):
                ja, jb = max(runs[r, 0], w0), min(runs[r, 1], w1)
                if jb <= ja:  # (a negative end would slice from the other side)
                    continue
                ia, ib = ja - off, jb - off
                stay = cost[lev, k - s, ia:ib]
                below, above = near[s - 1, lev, 0, runs[r, 2], ia:ib], \
                    near[s - 1, lev, 1, runs[r, 3], ia:ib]
                out = dep[lev, f, ja:jb]
                for q in range(out.size):
                    out[q] = _depart(stay[q], below[q], above[q], change_penalty)


@njit(cache=True, nogil=True, inline='always')
def _depart(stay, below, above, change_penalty):  # pragma: no cover
    """A link's departure: from its own level, else the cheapest level in reach below,
    then above, plus the penalty (ties keep the earlier; ``departure_level`` names it)."""
    y = below + change_penalty
    v = y if y < stay else stay
    z = above + change_penalty
    return z if z < v else v


@njit(cache=True, nogil=True)
def relax_departed(cost, k, kb, costs, span, offset, usable, lo, hi, base, dep,
                   pred):  # pragma: no cover
    """Step 2 for sweep column k: every link into it at every usable level, from its
    departure (``departures``), costs ``costs[:, kb]``; only links out of the windows
    (``settle_column``). Families in order; ties keep the first found."""
    n_lev, n_rows = cost.shape[0], cost.shape[2]
    for lev in range(n_lev):
        if not usable[lev]:
            continue
        for f in range(span.size):
            s, off = span[f], offset[f]
            if s > k:
                continue
            j0, j1 = _window(off, lo[k - s], hi[k - s], n_rows)
            if j1 <= j0:
                continue
            src, t = dep[lev, f, j0:j1], costs[lev, kb, f, j0 - base[k]:j1 - base[k]]
            best, fam = cost[lev, k, j0:j1], pred[lev, k, j0:j1]
            code = np.int32(f)
            for q in range(j1 - j0):
                cand = src[q] + t[q]
                better = cand < best[q]
                best[q] = cand if better else best[q]
                fam[q] = code if better else fam[q]


@njit(cache=True, nogil=True)
def relax_block(cost, k0, k1, costs, base, span, offset, usable, run_ptr, runs,
                change_penalty, near, combos, dep, pred, merge, merged, prune, go, limit, lo,
                hi):  # pragma: no cover
    """Step 2 for sweep columns ``k0 .. k1 - 1`` (those before k0 final) with link costs
    ``costs[L, >= k1 - k0, F, W]`` (row j of column k in slot ``j - base[k]``) that do not
    depend on the departure: the
    departures of ``departures`` and the relaxation of ``relax_departed`` in one pass,
    each column then settled (``settle_column``: ``prune``, ``go``, ``limit``, the windows
    ``lo``, ``hi``; only links out of the windows are relaxed). With ``merge``,
    ``merged[n_cols, F, n_rows]`` (inf before the sweep) gets each link relaxed at its
    cheapest cost over the usable levels: the graph with the levels merged and changes
    free, whose costs to go bound the 3-D graph's from below.

    run_ptr : ndarray [shape=(L * F + 1,), int], in: the runs of level l and family f are
        ``runs[run_ptr[l * F + f]:run_ptr[l * F + f + 1]]``.
    runs : ndarray [shape=(n_runs, 4), int], in: (first row, end row, from_below,
        from_above): destination rows of one family with the same reach, in order.
    combos : ndarray [shape=(L, S, U + 1, U + 1), bool], in: the reaches (below, above)
        that some run of a family of span s into level l has (``combos[l, s - 1, b, a]``).
    dep : ndarray [shape=(S, L, U + 1, U + 1, n_rows), float64], scratch: the departure
        of each origin node for each such reach, computed once per column and level (for
        every family that has it) instead of once per link.
    Within a run the arrays are contiguous slices from 0 and the reach is fixed, so the
    loop vectorises as ``_kernels.relax_family``'s does.
    """
    n_lev, n_fam, n_reach = cost.shape[0], span.size, combos.shape[2]
    for k in range(max(k0, 1), k1):
        kb = k - k0
        near_costs(cost, k, usable, lo, hi, near)
        for s in range(1, min(near.shape[0], k) + 1):
            i0, i1 = lo[k - s], hi[k - s]
            for lev in range(n_lev):
                if not usable[lev]:
                    continue
                stay = cost[lev, k - s, i0:i1]
                for b in range(n_reach):
                    below = near[s - 1, lev, 0, b, i0:i1]
                    for a in range(n_reach):
                        if combos[lev, s - 1, b, a]:
                            above, out = near[s - 1, lev, 1, a, i0:i1], dep[s - 1, lev, b, a,
                                                                           i0:i1]
                            for q in range(i1 - i0):
                                out[q] = _depart(stay[q], below[q], above[q], change_penalty)
        for lev in range(n_lev):
            if not usable[lev]:
                continue
            for f in range(n_fam):
                s, off = span[f], offset[f]
                if s > k:
                    continue
                code = np.int32(f)
                w0, w1 = lo[k - s] + off, hi[k - s] + off
                for r in range(run_ptr[lev * n_fam + f], run_ptr[lev * n_fam + f + 1]):
                    ja, jb = max(runs[r, 0], w0), min(runs[r, 1], w1)
                    if jb <= ja:  # (a negative end would slice from the other side)
                        continue
                    src = dep[s - 1, lev, runs[r, 2], runs[r, 3], ja - off:jb - off]
                    t = costs[lev, kb, f, ja - base[k]:jb - base[k]]
                    best, fam = cost[lev, k, ja:jb], pred[lev, k, ja:jb]
                    for q in range(t.size):
                        cand = src[q] + t[q]
                        better = cand < best[q]
                        best[q] = cand if better else best[q]
                        fam[q] = code if better else fam[q]
                    if merge:
                        m = merged[k, f, ja:jb]
                        for q in range(t.size):
                            m[q] = t[q] if t[q] < m[q] else m[q]
        settle_column(cost, pred, k, prune, go, limit, lo, hi)


@njit(cache=True, nogil=True)
def relax_back_block(go, k0, k1, costs, base, span, offset, usable, run_ptr, runs,
                     change_penalty):  # pragma: no cover
    """The sweep backwards over the links into columns ``k1 - 1`` down to ``k0`` (costs as
    ``relax_block``'s; ``go`` final from column k1 on): each link into (l, k, j) offers its
    origin ``go[l, k, j] + cost`` at level l and that plus ``change_penalty`` at each usable
    level in its reach, the links ``relax_block`` relaxes."""
    n_lev, n_fam = go.shape[0], span.size
    for k in range(k1 - 1, k0 - 1, -1):
        kb = k - k0
        for lev in range(n_lev):
            if not usable[lev]:
                continue
            for f in range(n_fam):
                s, off = span[f], offset[f]
                if s > k:
                    continue
                for r in range(run_ptr[lev * n_fam + f], run_ptr[lev * n_fam + f + 1]):
                    ja, jb, b, a = runs[r, 0], runs[r, 1], runs[r, 2], runs[r, 3]
                    ia, ib = ja - off, jb - off
                    here, t = go[lev, k, ja:jb], costs[lev, kb, f, ja - base[k]:jb - base[k]]
                    own = go[lev, k - s, ia:ib]
                    for q in range(t.size):
                        w = here[q] + t[q]
                        own[q] = w if w < own[q] else own[q]
                    for u in range(-b, a + 1):
                        src = lev + u
                        if u == 0 or not 0 <= src < n_lev or not usable[src]:
                            continue
                        other = go[src, k - s, ia:ib]
                        for q in range(t.size):
                            w = here[q] + t[q] + change_penalty
                            other[q] = w if w < other[q] else other[q]


@njit(cache=True, nogil=True)
def departure_level(c, lev, n_below, n_above, usable, change_penalty):  # pragma: no cover
    """The level a link into level ``lev`` left from, given its origin's final costs
    ``c[L]`` and its reach: the choice of ``near_costs`` (the nearest level on ties) and
    ``_depart`` (the own level, then below, then above)."""
    v, vs = c[lev], lev
    for side in range(2):
        step, reach = (-1, n_below) if side == 0 else (1, n_above)
        near, near_src = np.inf, lev
        for u in range(1, reach + 1):
            src = lev + step * u
            if 0 <= src < c.size and usable[src] and c[src] < near:
                near, near_src = c[src], src
        y = near + change_penalty
        if y < v:
            v, vs = y, near_src
    return vs


@njit(cache=True, nogil=True)
def source_levels(cost, pred, span, offset, usable, from_below, from_above, change_penalty,
                  out):  # pragma: no cover
    """``out[L, n_cols, n_rows]``: the level each node's link left from
    (``departure_level``), NO_PRED where not reached (and at the origin)."""
    out[:, :, :] = NO_PRED
    for lev in range(cost.shape[0]):
        for k in range(1, cost.shape[1]):
            for j in range(cost.shape[2]):
                f = pred[lev, k, j]
                if f != NO_PRED:
                    out[lev, k, j] = departure_level(
                        cost[:, k - span[f], j - offset[f]], lev, from_below[lev, f, j],
                        from_above[lev, f, j], usable, change_penalty)


@njit(cache=True, nogil=True)
def trace_back(cost, pred, span, offset, usable, from_below, from_above, change_penalty,
               dest_row, lev):  # pragma: no cover
    """Step 3 from the destination at level ``lev``: the path's (rows, sweep columns,
    levels) from the origin, each node's link (``pred``) and the level it left from
    (``departure_level``)."""
    n = cost.shape[1]
    rows, steps, levels = np.empty(n, np.int64), np.empty(n, np.int64), np.empty(n, np.int64)
    rows[0], steps[0], levels[0] = dest_row, n - 1, lev
    m = 1
    while steps[m - 1] > 0:
        k, j, lv = steps[m - 1], rows[m - 1], levels[m - 1]
        f = pred[lv, k, j]
        s, i = span[f], j - offset[f]
        rows[m], steps[m] = i, k - s
        levels[m] = departure_level(cost[:, k - s, i], lv, from_below[lv, f, j],
                                    from_above[lv, f, j], usable, change_penalty)
        m += 1
    return rows[:m][::-1].copy(), steps[:m][::-1].copy(), levels[:m][::-1].copy()


@njit(cache=True, nogil=True)
def _step_of(t, step_s, guess):  # pragma: no cover
    """(step, weight of the next step) of a time as ``_kernels.sweep_time`` finds them:
    step -1 where not reached; the last step held past its time. ``guess`` (a step found
    for a nearby time, or -1) is tried first: the same answer, found sooner."""
    n_steps = step_s.size
    if not t < np.inf:
        return -1, np.float32(0.0)
    if n_steps == 1 or t >= step_s[n_steps - 1]:
        return n_steps - 1, np.float32(0.0)
    st = guess
    if not (0 <= st <= n_steps - 2 and (st == 0 or t >= step_s[st])
            and (st == n_steps - 2 or t < step_s[st + 1])):
        st = 0
        while st < n_steps - 2 and t >= step_s[st + 1]:
            st += 1
    return st, np.float32(min(max((t - step_s[st]) / (step_s[st + 1] - step_s[st]), 0.0),
                              1.0))


@njit(cache=True, nogil=True)
def _lerp_run(w_a, w_b, take, out):  # pragma: no cover
    """``out = (1 - take) * w_a + take * w_b`` in float32, as ``_kernels._lerp_rows``."""
    one = np.float32(1.0)
    for q in range(out.size):
        out[q] = (one - take[q]) * w_a[q] + take[q] * w_b[q]


@njit(cache=True, nogil=True)
def timed_costs(k, dep, lo, hi, dist_m, cos_b, sin_b, span, offset, coarse, chan, east_sign,
                cell_start, cell_row, col_cell, weights, cols, step_s, tas_mps, model, fast,
                fine, have, step_at, take, w_o, w_d, out):  # pragma: no cover
    """Link times [s] into sweep column k in time: a link's wind, at both its ends, is the
    wind at its departure ``dep[l, f, j]`` (``departures``), linearly between the forecast
    steps, the last held, as ``_kernels.sweep_time`` takes it (the same float32 numbers).

    coarse, chan [L, n_steps, 4], east_sign, cell_start, cell_row, col_cell, weights, cols,
    step_s : as for ``_kernels.sweep_time``, one channel set per level.
    lo, hi [n_cols] : only the links out of the rows ``lo[k] .. hi[k] - 1`` of each column
        (``settle_column``) are computed; the others' slots are left as they are.
    fine [n_slots, L, n_steps + 1, 4, n_rows], have [n_slots, L, n_steps] : the ring of
        columns' fine winds per step (slot n_steps stays 0), in/out; n_slots = max span + 1.
    tas_mps [L] float64 : each level's true airspeed [m/s].
    step_at [F, n_rows] int, take [F, n_rows] float32, w_o, w_d [4, n_rows] : scratch.
    out [L, 1, F, n_rows] : out.

    Called for k = 1, 2, ... in order (column k's slot is emptied first).
    """
    n_slots, n_lev, n_steps = fine.shape[0], fine.shape[1], step_s.size
    n_rows = dist_m.shape[1]
    if k == 1:
        have[:, :, :] = False
    sl = k % n_slots
    have[sl, :, :] = False
    for lev in range(n_lev):
        # The step of every departure, then those steps ready at both ends of the links.
        for s in range(1, min(n_slots - 1, k) + 1):
            first, last = n_steps, -1
            for f in range(span.size):
                if span[f] != s:
                    continue
                guess = -1
                for j in range(max(0, offset[f], lo[k - s] + offset[f]),
                               min(n_rows, n_rows + offset[f], hi[k - s] + offset[f])):
                    st, a = _step_of(dep[lev, f, j], step_s, guess)
                    step_at[f, j], take[f, j] = st, a
                    if st >= 0:
                        guess = st
                        first, last = min(first, st), max(last, min(st + 1, n_steps - 1))
            for col, slot in ((k - s, (k - s) % n_slots), (k, sl)):
                _ensure_steps(fine[slot, lev], have[slot, lev], first, last, coarse,
                              chan[lev], east_sign, cell_start, cell_row, col_cell[cols[col]],
                              weights[cols[col]])
        fk = fine[sl, lev]
        for f in range(span.size):
            s, off = span[f], offset[f]
            if s > k:
                continue
            fo = fine[(k - s) % n_slots, lev]
            j0, j1 = _window(off, lo[k - s], hi[k - s], n_rows)
            if j1 <= j0:
                continue
            ja = j0
            while ja < j1:  # runs of rows that leave in one step interval: contiguous loops
                st = step_at[f, ja]
                jb = ja + 1
                while jb < j1 and step_at[f, jb] == st:
                    jb += 1
                if st >= 0:
                    tk = take[f, ja:jb]
                    for ch in range(4):
                        _lerp_run(fo[st, ch, ja - off:jb - off], fo[st + 1, ch, ja - off:jb - off],
                                  tk, w_o[ch, ja - off:jb - off])
                        _lerp_run(fk[st, ch, ja:jb], fk[st + 1, ch, ja:jb], tk, w_d[ch, ja:jb])
                ja = jb
            family_rows(dist_m[f], cos_b[f], sin_b[f], off, w_o, w_d, tas_mps[lev], model,
                        fast, j0, j1, out[lev, 0, f])


@njit(cache=True, nogil=True)
def scale_costs(out, rate, k0, n, span, offset, lo, hi, base, n_rows):  # pragma: no cover
    """``out[l, b, f, j] = float32(float64(out[l, b, f, j]) * rate[l, k0 + b, f])`` for the
    block's first ``n`` columns (slot ``j - base[k]`` of row j): link costs times a factor
    per link (the thrust limit's), rounded to float32 once; only the links out of the
    windows ``lo .. hi - 1`` (those ``static_costs`` computed)."""
    for lev in range(out.shape[0]):
        for b in range(n):
            k = k0 + b
            for f in range(out.shape[2]):
                s, off = span[f], offset[f]
                if s > k:
                    continue
                j0, j1 = _window(off, lo[k - s], hi[k - s], n_rows)
                r = rate[lev, k, f]
                row = out[lev, b, f]
                for j in range(j0, j1):
                    row[j - base[k]] = np.float32(np.float64(row[j - base[k]]) * r)


@njit(cache=True, nogil=True)
def merged_costs(dist_m, cos_b, sin_b, span, offset, wind, k0, k1, tas_mps, model, fast,
                 rate, usable, scratch, merged):  # pragma: no cover
    """``merged[k, f, j]``, for the sweep columns ``k0 .. k1 - 1``: a lower bound of every
    usable level's link cost that ``static_costs`` (with ``scale``) gives family f into row
    j of column k, within ``MERGED_UNDER`` of their least (inf where the origin is off the
    grid), without the block of every level's costs. The paper's model: each time scaled
    in float32 (a third faster than float64) and kept as it is computed; the triangle's: a
    row of ``scratch[n_rows]`` at a time, scaled as ``static_costs`` does; the least then
    times ``1 - MERGED_UNDER``, which covers the float32 product's two roundings (1.2e-7)."""
    n_rows = dist_m.shape[1]
    zero, inf = np.float32(0.0), np.float32(np.inf)
    under = np.float32(1.0 - MERGED_UNDER)
    for k in range(max(k0, 1), k1):
        for f in range(span.size):
            s, off = span[f], offset[f]
            best = merged[k, f]
            best[:] = np.inf
            if s > k:
                continue
            j0, j1 = max(0, off), min(n_rows, n_rows + off)
            i0 = j0 - off
            d, cs, sn, keep = dist_m[f, j0:j1], cos_b[f, j0:j1], sin_b[f, j0:j1], best[j0:j1]
            for lev in range(wind.shape[0]):
                if not usable[lev]:
                    continue
                if model == PAPER:  # family_rows' loop, fused (30 % faster than a scratch row)
                    r, tas = np.float32(rate[lev, k, f]), np.float32(tas_mps[lev])
                    no_pos, no_neg, eo_pos, eo_neg, nd_pos, nd_neg, ed_pos, ed_neg = \
                        _wind_rows(wind[lev, k - s], wind[lev, k], i0, j0, j1 - j0)
                    for q in range(j1 - j0):
                        ground_mps = paper_ground_mps(tas, cs[q], sn[q], no_pos[q], no_neg[q],
                                                      nd_pos[q], nd_neg[q], eo_pos[q],
                                                      eo_neg[q], ed_pos[q], ed_neg[q])
                        v = (d[q] / ground_mps if ground_mps > zero else inf) * r
                        keep[q] = v if v < keep[q] else keep[q]
                    continue
                family_rows(dist_m[f], cos_b[f], sin_b[f], off, wind[lev, k - s],
                            wind[lev, k], tas_mps[lev], model, fast, j0, j1, scratch)
                r64 = rate[lev, k, f]
                for j in range(j0, j1):
                    v = np.float32(np.float64(scratch[j]) * r64)
                    best[j] = v if v < best[j] else best[j]
            for q in range(j1 - j0):
                keep[q] = keep[q] * under


@njit(cache=True, nogil=True)
def path_times(dist_m, cos_b, sin_b, offset, wind, tas_mps, model, fast, k_from, k_to, row_to,
               level, family, scratch, times):  # pragma: no cover
    """``times[q]`` (float64): the float32 time ``family_rows`` gives the link q of a path,
    family ``family[q]`` from column ``k_from[q]`` into row ``row_to[q]`` of column
    ``k_to[q]``, flown at ``level[q]`` (that row alone, in ``scratch[n_rows]``)."""
    for q in range(times.size):
        f, lev, j = family[q], level[q], row_to[q]
        scratch[j] = np.inf  # (a link off the grid stays inf: family_rows leaves it)
        family_rows(dist_m[f], cos_b[f], sin_b[f], offset[f], wind[lev, k_from[q]],
                    wind[lev, k_to[q]], tas_mps[lev], model, fast, j, j + 1, scratch)
        times[q] = np.float64(scratch[j])
