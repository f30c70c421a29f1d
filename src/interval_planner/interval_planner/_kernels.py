"""Numba kernels of the planner. Callers validate; these trust their inputs.

Every kernel releases the GIL (``nogil``): a node plans in a worker thread while its executor
keeps serving.

Layout conventions (see ``grid.LinkGeometry`` and ``planner.Planner``):

- A column is one meridian of the planning grid, in sweep order; rows are latitudes.
- Links come in families: family f joins row ``j - offset[f]`` of column ``k - span[f]`` to
  row ``j`` of column k. Its geometry is stored by destination row ``[f, j]``, so the inner
  loops run over contiguous memory. The paper's stencil is span 1, offsets -K..K.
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
def family_times(dist, cos_b, sin_b, off, w_o, w_d, tas_mps, model, fast,
                 out):  # pragma: no cover
    """Times [s] of the links of one family (row offset ``off``) between two columns, into
    every destination row: ``family_rows`` over the whole column."""
    family_rows(dist, cos_b, sin_b, off, w_o, w_d, tas_mps, model, fast, 0, dist.size, out)


@njit(cache=True, nogil=True, inline='always')
def paper_ground_mps(tas, c, s, no_pos, no_neg, nd_pos, nd_neg, eo_pos, eo_neg, ed_pos,
                     ed_neg):  # pragma: no cover
    """The paper's ground speed [m/s] (float32) of a link of bearing cos ``c``, sin ``s``:
    ``tas`` plus the mean of its ends' winds along the bearing, each wind component the
    channel its sign selects (``*_pos`` where the bearing's component is >= 0), origin
    ``o`` and destination ``d``. Selected by multiplying with exact 0/1 masks: branch-free,
    so the loops that call it (inlined) vectorise; the division stays in the caller."""
    zero, half, one = np.float32(0.0), np.float32(0.5), np.float32(1.0)
    mc, ms = np.float32(c >= zero), np.float32(s >= zero)
    wn = mc * (no_pos + nd_pos) + (one - mc) * (no_neg + nd_neg)
    we = ms * (eo_pos + ed_pos) + (one - ms) * (eo_neg + ed_neg)
    return tas + half * (c * wn + s * we)


@njit(cache=True, nogil=True)
def family_rows(dist, cos_b, sin_b, off, w_o, w_d, tas_mps, model, fast, j_lo, j_hi,
                out):  # pragma: no cover
    """Times [s] of the links of one family (row offset ``off``) between two columns, into
    the destination rows ``j_lo .. j_hi - 1``.

    dist, cos_b, sin_b : ndarray [shape=(n_rows,), float32], in: link length [m], cos and
        sin of the bearing at the link's origin, by destination row.
    w_o, w_d : ndarray [shape=(4, n_rows), float32], in: winds of the origin and destination
        column.
    model : int, PAPER or TRIANGLE; fast : bool, TRIANGLE only: the fast bound (smallest
        |crosswind|) or the slow one.
    out : ndarray [shape=(n_rows,), float32], out: time of the link into each destination
        row [s]; inf where unflyable. Rows whose origin row is off the grid, and rows
        outside ``j_lo .. j_hi - 1``, are untouched.

    Every operation is a correctly rounded, monotone float32 operation, so a wind that is
    larger everywhere never gives a longer time: interval bounds stay bounds after rounding.
    """
    n_rows = dist.size
    tas = np.float32(tas_mps)
    zero, half, one = np.float32(0.0), np.float32(0.5), np.float32(1.0)
    inf = np.float32(np.inf)
    fast_mask = np.float32(1.0 if fast else 0.0)
    # Slices that start at 0 let LLVM drop negative-index handling and vectorise.
    j0, j1 = max(0, off, j_lo), min(n_rows, n_rows + off, j_hi)
    if j1 <= j0:
        return
    i0, i1 = j0 - off, j1 - off
    d, cs, sn, t = dist[j0:j1], cos_b[j0:j1], sin_b[j0:j1], out[j0:j1]
    no_pos, no_neg = w_o[0, i0:i1], w_o[1, i0:i1]
    eo_pos, eo_neg = w_o[2, i0:i1], w_o[3, i0:i1]
    nd_pos, nd_neg = w_d[0, j0:j1], w_d[1, j0:j1]
    ed_pos, ed_neg = w_d[2, j0:j1], w_d[3, j0:j1]
    if model == PAPER:  # a loop of its own: the hot one, kept simple enough to vectorise
        for q in range(j1 - j0):
            ground_mps = paper_ground_mps(tas, cs[q], sn[q], no_pos[q], no_neg[q], nd_pos[q],
                                          nd_neg[q], eo_pos[q], eo_neg[q], ed_pos[q],
                                          ed_neg[q])
            t[q] = d[q] / ground_mps if ground_mps > zero else inf
        return
    for q in range(j1 - j0):
        c, s = cs[q], sn[q]
        mc, ms = np.float32(c >= zero), np.float32(s >= zero)
        wn = mc * (no_pos[q] + nd_pos[q]) + (one - mc) * (no_neg[q] + nd_neg[q])
        we = ms * (eo_pos[q] + ed_pos[q]) + (one - ms) * (eo_neg[q] + ed_neg[q])
        tail = half * (c * wn + s * we)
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
        t[q] = d[q] / ground_mps if (rad > zero and ground_mps > zero) else inf


@njit(cache=True, nogil=True)
def relax_family(cost_src, times, off, span, cost_dst, pred_row, pred_span):  # pragma: no cover
    """One Bellman relaxation (step 2) of the links of one family into a column.

    cost_src : ndarray [shape=(n_rows,)], in: arrival times at the family's origin column.
    times : ndarray [shape=(n_rows,)], in: link times by destination row (family_times).
    cost_dst, pred_row, pred_span : ndarray [shape=(n_rows,)], in/out: best arrival time at
        the destination column, the row and the column span it came from.
    """
    n_rows = times.size
    j0, j1 = max(0, off), min(n_rows, n_rows + off)
    src, t = cost_src[j0 - off:j1 - off], times[j0:j1]
    best, row, came = cost_dst[j0:j1], pred_row[j0:j1], pred_span[j0:j1]
    for q in range(j1 - j0):
        cand = src[q] + t[q]
        if cand < best[q]:
            best[q] = cand
            row[q] = j0 - off + q
            came[q] = span


@njit(cache=True, nogil=True)
def sweep(dist_m, cos_b, sin_b, span, offset, wind, tas_mps, model, fast, origin_row, cost,
          pred_row, pred_span):  # pragma: no cover
    """Layered Bellman sweep over a link stencil (steps 1-2), link times computed as it goes.

    dist_m, cos_b, sin_b : ndarray [shape=(F, n_rows), float32], in: geometry of each link
        family f (span ``span[f]`` columns, row offset ``offset[f]``) by destination row.
    wind : ndarray [shape=(n_cols, 4, n_rows), float32], in: winds in sweep order.
    cost : ndarray [shape=(n_cols, n_rows)], out: earliest arrival time at each node [s].
    pred_row, pred_span : ndarray [shape=(n_cols, n_rows)], out: where each node was reached
        from: row, and columns back (NO_PRED where not reached).
    Families are processed in order, so ties go to the first family listed.
    """
    times = np.empty(dist_m.shape[1], dtype=np.float32)
    cost[:, :] = np.inf
    pred_row[:, :] = NO_PRED
    pred_span[:, :] = NO_PRED
    cost[0, origin_row] = 0.0
    for k in range(1, wind.shape[0]):
        for f in range(span.size):
            s = span[f]
            if s > k:
                continue
            family_times(dist_m[f], cos_b[f], sin_b[f], offset[f], wind[k - s], wind[k],
                         tas_mps, model, fast, times)
            relax_family(cost[k - s], times, offset[f], s, cost[k], pred_row[k], pred_span[k])


@njit(cache=True, parallel=True, nogil=True)
def sweep_batch(dist_m, cos_b, sin_b, span, offset, winds, tas_mps, model, fast, origin_row,
                cost, pred_row, pred_span):  # pragma: no cover
    """:func:`sweep` for a batch of winds ``[B, n_cols, 4, n_rows]`` with ``fast[B]``, in
    parallel over B."""
    for b in prange(winds.shape[0]):
        sweep(dist_m, cos_b, sin_b, span, offset, winds[b], tas_mps, model, fast[b],
              origin_row, cost[b], pred_row[b], pred_span[b])


@njit(cache=True, parallel=True, nogil=True)
def link_time_table(dist_m, cos_b, sin_b, offset, wind, tas_mps, model, fast,
                    out):  # pragma: no cover
    """All link times of a one-column stencil: ``out[k, f]`` from column k to k + 1.

    out : ndarray [shape=(n_cols - 1, F, n_rows)], out; slots off the grid are set to inf.
    """
    out[:] = np.inf
    for k in prange(wind.shape[0] - 1):
        for f in range(offset.size):
            family_times(dist_m[f], cos_b[f], sin_b[f], offset[f], wind[k], wind[k + 1],
                         tas_mps, model, fast, out[k, f])


@njit(cache=True, nogil=True)
def sweep_table(times, offset, origin_row, cost, pred_row):  # pragma: no cover
    """Layered Bellman sweep over precomputed link times ``[n_cols - 1, F, n_rows]`` of a
    one-column stencil. Equal, to the last bit, to :func:`sweep` on the same stencil."""
    pred_span = np.empty(times.shape[2], dtype=pred_row.dtype)
    cost[:, :] = np.inf
    pred_row[:, :] = NO_PRED
    cost[0, origin_row] = 0.0
    for k in range(times.shape[0]):
        for f in range(offset.size):
            relax_family(cost[k], times[k, f], offset[f], 1, cost[k + 1], pred_row[k + 1],
                         pred_span)


@njit(cache=True, parallel=True, nogil=True)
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


@njit(cache=True, parallel=True, nogil=True)
def shepard_sweep_columns(field, row_cell, col_cell, weights, cols, sign,
                          out):  # pragma: no cover
    """:func:`shepard_apply` at the grid columns ``cols`` only, in sweep order, cast to
    float32 and times ``sign`` (1, or -1 for a mirrored sweep's east channels): ``out[k, r]
    = sign * float32(the same float64 sum)``, the values of ``shepard_apply(...)[cols]`` cast
    and signed, to the bit, without the whole grid's float64 field.

    cols : ndarray [shape=(n_sweep,), int], in: the grid column of each sweep column.
    out : ndarray [shape=(n_sweep, n_rows), float32], out (a strided view is fine).
    """
    s = np.float32(sign)
    for k in prange(cols.size):
        c = cols[k]
        jc = col_cell[c]
        for r in range(row_cell.size):
            ic = row_cell[r]
            w = weights[c, r]
            out[k, r] = s * np.float32(w[0] * field[ic, jc] + w[1] * field[ic + 1, jc]
                                       + w[2] * field[ic, jc + 1]
                                       + w[3] * field[ic + 1, jc + 1])


@njit(cache=True, nogil=True)
def shepard_column(coarse, chan, east_sign, cell_start, cell_row, jc, weights, out
                   ):  # pragma: no cover
    """The four wind channels of one planning-grid column from the coarse fields, float32.

    coarse : ndarray [shape=(U, n_lat, n_lon), float64], in: distinct coarse fields.
    chan : ndarray [shape=(4,), int], in: the field of each channel (index into ``coarse``).
    east_sign : float, in: 1, or -1 to negate channels 2 and 3 (a mirrored, westbound sweep).
    cell_start, cell_row : ndarray [shape=(n_cells + 1,) and (n_cells,), int], in: the fine
        rows ``cell_start[c]:cell_start[c + 1]`` lie in coarse cell row ``cell_row[c]``.
    jc : int, in: the coarse cell column of this column.
    weights : ndarray [shape=(4, n_rows), float64], in: this column's Shepard weights,
        corner by corner (``ShepardWeights.weights[col]`` transposed).
    out : ndarray [shape=(4, n_rows), float32], out.

    Equal to the bit to :func:`shepard_apply` cast to float32 (the same float64 sum in the
    same order); walking the rows of one coarse cell at a time keeps the loops contiguous.
    """
    f0, f1, f2, f3 = coarse[chan[0]], coarse[chan[1]], coarse[chan[2]], coarse[chan[3]]
    o0, o1, o2, o3 = out[0], out[1], out[2], out[3]
    w0, w1, w2, w3 = weights[0], weights[1], weights[2], weights[3]
    for c in range(cell_row.size):
        ic = cell_row[c]
        a00, a10, a01, a11 = f0[ic, jc], f0[ic + 1, jc], f0[ic, jc + 1], f0[ic + 1, jc + 1]
        b00, b10, b01, b11 = f1[ic, jc], f1[ic + 1, jc], f1[ic, jc + 1], f1[ic + 1, jc + 1]
        c00, c10, c01, c11 = f2[ic, jc], f2[ic + 1, jc], f2[ic, jc + 1], f2[ic + 1, jc + 1]
        d00, d10, d01, d11 = f3[ic, jc], f3[ic + 1, jc], f3[ic, jc + 1], f3[ic + 1, jc + 1]
        for r in range(cell_start[c], cell_start[c + 1]):
            x0, x1, x2, x3 = w0[r], w1[r], w2[r], w3[r]
            o0[r] = np.float32(x0 * a00 + x1 * a10 + x2 * a01 + x3 * a11)
            o1[r] = np.float32(x0 * b00 + x1 * b10 + x2 * b01 + x3 * b11)
            o2[r] = np.float32(east_sign * (x0 * c00 + x1 * c10 + x2 * c01 + x3 * c11))
            o3[r] = np.float32(east_sign * (x0 * d00 + x1 * d10 + x2 * d01 + x3 * d11))


@njit(cache=True, nogil=True)
def _lerp_rows(w_a, w_b, keep, take, out):  # pragma: no cover
    """``out = keep * w_a + take * w_b`` (float32, ``keep = 1 - take``): the wind between
    two steps, monotone in both, so interval bounds stay bounds after rounding."""
    for q in range(out.size):
        out[q] = keep[q] * w_a[q] + take[q] * w_b[q]


@njit(cache=True, nogil=True)
def _paper_times_in_time(dist, cos_b, sin_b, n_o, e_o, n_a, n_b, e_a, e_b, keep, take,
                         tas_mps, out):  # pragma: no cover
    """Eq. (6) link times of one run of links whose wind channels are known (every link of
    the family has the same sign of cos and sin): origin-end winds ``n_o, e_o``, destination
    winds between the steps ``n_a, n_b`` and ``e_a, e_b`` at the origins' times. Equal to
    :func:`family_times` on the same winds (its 0/1 masks select exactly)."""
    tas = np.float32(tas_mps)
    zero, half = np.float32(0.0), np.float32(0.5)
    inf = np.float32(np.inf)
    for q in range(out.size):
        wn = n_o[q] + (keep[q] * n_a[q] + take[q] * n_b[q])
        we = e_o[q] + (keep[q] * e_a[q] + take[q] * e_b[q])
        ground_mps = tas + half * (cos_b[q] * wn + sin_b[q] * we)
        out[q] = dist[q] / ground_mps if ground_mps > zero else inf


@njit(cache=True, nogil=True)
def _ensure_steps(fine, have, first, last, coarse, chan, east_sign, cell_start, cell_row, jc,
                  weights):  # pragma: no cover
    """Interpolate the steps ``first..last`` of one column that are not there yet."""
    for st in range(first, last + 1):
        if not have[st]:
            shepard_column(coarse, chan[st], east_sign, cell_start, cell_row, jc, weights,
                           fine[st])
            have[st] = True


@njit(cache=True, nogil=True)
def sweep_time(dist_m, cos_b, sin_b, span, offset, north_ch, east_ch, coarse, chan, east_sign,
               cell_start, cell_row, col_cell, weights, cols, step_s, tas_mps, model, fast,
               origin_row, cost, pred_row, pred_span):  # pragma: no cover
    """:func:`sweep` in time: the wind of a link (at both its ends) is taken at the time the
    aircraft leaves its origin node, the earliest arrival there (0 at the origin), linearly
    between the forecast steps; a time past the last step holds the last step.

    dist_m, cos_b, sin_b, span, offset : the link stencil, as for :func:`sweep`.
    north_ch, east_ch : ndarray [shape=(F,), int], in: the north (0 or 1) and east (2 or 3)
        channel that every link of family f uses, or -1 where its links differ.
    coarse, east_sign, cell_start, cell_row : as for :func:`shepard_column`.
    chan : ndarray [shape=(n_steps, 4), int], in: each step's channels (into ``coarse``).
    col_cell : ndarray [shape=(n_grid_cols,), int], in: coarse cell column of each grid
        column; weights : ndarray [shape=(n_grid_cols, 4, n_rows), float64], in: Shepard
        weights by grid column; cols : ndarray [shape=(n_cols,), int], in: the grid column of
        each sweep column.
    step_s : ndarray [shape=(n_steps,), float64], in: the steps' times from departure [s],
        increasing.
    cost, pred_row, pred_span : ndarray [shape=(n_cols, n_rows)], out: as for :func:`sweep`.

    Exact for the time-dependent graph when link times are FIFO (leaving later never
    arrives earlier; the planner checks a sufficient bound first): the earliest arrival at
    a node is then reached through the earliest arrival at a predecessor, so the sweep in
    column order (the graph is a DAG) needs no revisits.

    Only the steps that the sweep reaches are interpolated to the fine grid, column by
    column: once column k is final (the sweep has passed it), its arrival times say which
    step intervals its rows lie in, and column k is interpolated at those steps only; a
    column that links leave at those times needs the same steps at the destination end.
    Steps that no arrival time falls in (or next to) are never read. Rows in one step
    interval come in runs (times change smoothly along a column), and each run is one
    contiguous loop. The winds are the same float32 numbers as ``Planner.sweep_winds``
    interpolated in time as ``(1 - a) w0 + a w1``.
    """
    n_cols, n_rows, n_steps = cols.size, dist_m.shape[1], step_s.size
    n_slots = np.max(span) + 1  # the columns in reach of the one being swept: a ring
    # Fine winds of a ring column at each step; slot n_steps stays 0 (the held last step's
    # partner, with weight 0).
    fine = np.zeros((n_slots, n_steps + 1, 4, n_rows), dtype=np.float32)
    have = np.zeros((n_slots, n_steps), dtype=np.bool_)
    w_at = np.zeros((n_slots, 4, n_rows), dtype=np.float32)  # each column at its own times
    take = np.zeros((n_slots, n_rows), dtype=np.float32)  # weight of the step above
    keep = np.ones((n_slots, n_rows), dtype=np.float32)  # 1 - take
    run_start = np.zeros((n_slots, n_rows + 1), dtype=np.int64)
    run_step = np.zeros((n_slots, n_rows), dtype=np.int64)  # -1: rows not reached
    n_runs = np.zeros(n_slots, dtype=np.int64)
    lo = np.zeros(n_slots, dtype=np.int64)  # steps of a column's reached rows
    hi = np.full(n_slots, -1, dtype=np.int64)  # -1: none reached
    times = np.full(n_rows, np.inf, dtype=np.float32)
    w_d = np.zeros((4, n_rows), dtype=np.float32)
    one = np.float32(1.0)
    cost[:, :] = np.inf
    pred_row[:, :] = NO_PRED
    pred_span[:, :] = NO_PRED
    cost[0, origin_row] = 0.0
    for k in range(n_cols):
        sl = k % n_slots
        have[sl, :] = False
        jc, w_col, fk = col_cell[cols[k]], weights[cols[k]], fine[sl]
        if k > 0:
            first, last = n_steps, -1
            for s in range(1, min(n_slots - 1, k) + 1):
                src = (k - s) % n_slots
                if hi[src] >= 0:
                    first = min(first, lo[src])
                    last = max(last, min(hi[src] + 1, n_steps - 1))
            _ensure_steps(fk, have[sl], first, last, coarse, chan, east_sign, cell_start,
                          cell_row, jc, w_col)
            for f in range(span.size):
                s = span[f]
                src = (k - s) % n_slots
                if s > k or hi[src] < 0:
                    continue
                off = offset[f]
                i0, i1 = max(0, -off), min(n_rows, n_rows - off)
                cn, ce = north_ch[f], east_ch[f]
                paper = model == PAPER and cn >= 0 and ce >= 0
                for r in range(n_runs[src]):
                    st = run_step[src, r]
                    ia, ib = max(run_start[src, r], i0), min(run_start[src, r + 1], i1)
                    if st < 0 or ia >= ib:
                        continue
                    ja, jb = ia + off, ib + off
                    kp, tk = keep[src, ia:ib], take[src, ia:ib]
                    if paper:
                        _paper_times_in_time(
                            dist_m[f, ja:jb], cos_b[f, ja:jb], sin_b[f, ja:jb],
                            w_at[src, cn, ia:ib], w_at[src, ce, ia:ib], fk[st, cn, ja:jb],
                            fk[st + 1, cn, ja:jb], fk[st, ce, ja:jb], fk[st + 1, ce, ja:jb],
                            kp, tk, tas_mps, times[ja:jb])
                    else:
                        for ch in range(4):
                            _lerp_rows(fk[st, ch, ja:jb], fk[st + 1, ch, ja:jb], kp, tk,
                                       w_d[ch, ja:jb])
                if not paper:
                    family_times(dist_m[f], cos_b[f], sin_b[f], off, w_at[src], w_d, tas_mps,
                                 model, fast, times)
                # Links from rows not reached carry stale times; their cost inf keeps them out.
                relax_family(cost[k - s], times, off, s, cost[k], pred_row[k], pred_span[k])
        # Column k is final: the step interval of each row (in runs), and its own winds.
        c = cost[k]
        low, high, n_run, prev = n_steps, -1, 0, -2
        for i in range(n_rows):
            t = c[i]
            a = np.float32(0.0)
            if not t < np.inf:
                st = -1
            elif n_steps == 1 or t >= step_s[n_steps - 1]:
                st = n_steps - 1
            else:
                st = 0
                while st < n_steps - 2 and t >= step_s[st + 1]:
                    st += 1
                a = np.float32(min(max((t - step_s[st]) / (step_s[st + 1] - step_s[st]), 0.0),
                                   1.0))
            take[sl, i], keep[sl, i] = a, one - a
            if st >= 0:
                low, high = min(low, st), max(high, st)
            if st != prev:
                run_start[sl, n_run], run_step[sl, n_run] = i, st
                n_run, prev = n_run + 1, st
        run_start[sl, n_run] = n_rows
        n_runs[sl], lo[sl], hi[sl] = n_run, low, high
        if high < 0:
            continue
        _ensure_steps(fk, have[sl], low, min(high + 1, n_steps - 1), coarse, chan, east_sign,
                      cell_start, cell_row, jc, w_col)
        for r in range(n_run):
            st, ia, ib = run_step[sl, r], run_start[sl, r], run_start[sl, r + 1]
            if st >= 0:
                for ch in range(4):
                    _lerp_rows(fk[st, ch, ia:ib], fk[st + 1, ch, ia:ib], keep[sl, ia:ib],
                               take[sl, ia:ib], w_at[sl, ch, ia:ib])


@njit(cache=True, parallel=True, nogil=True)
def sweep_time_batch(dist_m, cos_b, sin_b, span, offset, north_ch, east_ch, coarse, chan,
                     east_sign, cell_start, cell_row, col_cell, weights, cols, step_s, tas_mps,
                     model, fast, origin_row, cost, pred_row, pred_span):  # pragma: no cover
    """:func:`sweep_time` for a batch: ``chan[B, n_steps, 4]`` (all into one ``coarse``),
    ``fast[B]``, ``cost[B]`` etc., in parallel over B."""
    for b in prange(chan.shape[0]):
        sweep_time(dist_m, cos_b, sin_b, span, offset, north_ch, east_ch, coarse, chan[b],
                   east_sign, cell_start, cell_row, col_cell, weights, cols, step_s, tas_mps,
                   model, fast[b], origin_row, cost[b], pred_row[b], pred_span[b])
