"""Numba kernels of the 3-D sweep's bounds that compile in no other module's functions
(:mod:`interval_planner._kernels_3d` has the sweep's): the one-level sweeps on the graph
with the levels merged (``merged_forward``, ``merged_backward``), a bounded mass pass's
cost to go (``pass_bound``), a path's cost as the sweep adds it (``path_cost``) and the
levels in reach of each link (``level_reach``). Callers validate; these trust their inputs.
Every kernel releases the GIL.
"""

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def level_reach(steps, side, out):  # pragma: no cover
    """``out[l, f, j]`` (int8): how many levels next to l on ``side`` (-1 below, +1 above)
    in a row have ``steps[l', f, j] >= |l' - l|`` (may change to l over the link), for
    ``levels._reach``. Returns ``(l, l')`` of the first level l (then nearest l') that a
    level l' may change to where a nearer one may not, else ``(-1, -1)``."""
    n_lev, n_fam, n_rows = steps.shape
    bad_lev, bad_src, bad_u = -1, -1, n_lev
    for lev in range(n_lev):
        for f in range(n_fam):
            for j in range(n_rows):
                run, count = True, 0
                for u in range(1, n_lev):
                    src = lev + side * u
                    if src < 0 or src >= n_lev:
                        break
                    can = steps[src, f, j] >= u
                    if can and not run and bad_lev < 0 and u < bad_u:
                        bad_src, bad_u = src, u
                    run = run and can
                    count += 1 if run else 0
                out[lev, f, j] = count
        if bad_src >= 0 and bad_lev < 0:
            bad_lev = lev
    return bad_lev, bad_src


@njit(cache=True, nogil=True)
def path_cost(link_times, rate, level, step, family, change_penalty):  # pragma: no cover
    """A path's cost as the sweep adds it (float64, in order): each level change's penalty,
    then its link's cost ``float32(link_times[q] * rate[level, step, family])`` at the
    link's destination (``level``, ``step``: the path's nodes; ``family``: its links)."""
    total = 0.0
    for q in range(family.size):
        lev, k = level[q + 1], step[q + 1]
        c = np.float64(np.float32(link_times[q] * rate[lev, k, family[q]]))
        total = (total + change_penalty if lev != level[q] else total) + c
    return total


@njit(cache=True, nogil=True)
def merged_forward(cost, pred, merged, scale, span, offset, track):  # pragma: no cover
    """The one-level sweep forwards on ``merged[n_cols, F, n_rows]`` link costs, each link
    into column k times ``scale[k]`` (in float64): ``cost[n_cols, n_rows]`` (inf but at the
    origin, in) the cheapest cost from the origin and, with ``track``, ``pred`` the family
    of its link (NO_PRED before); families in order, ties keep the first."""
    n_cols, n_rows = cost.shape
    for k in range(1, n_cols):
        w = scale[k]
        for f in range(span.size):
            s, off = span[f], offset[f]
            if s > k:
                continue
            j0, j1 = max(0, off), min(n_rows, n_rows + off)
            src, t = cost[k - s, j0 - off:j1 - off], merged[k, f, j0:j1]
            best, fam = cost[k, j0:j1], pred[k, j0:j1]
            code = np.int32(f)
            for q in range(j1 - j0):
                cand = src[q] + np.float64(t[q]) * w
                better = cand < best[q]
                best[q] = cand if better else best[q]
                if track:
                    fam[q] = code if better else fam[q]


@njit(cache=True, nogil=True)
def merged_backward(go, merged, scale, span, offset):  # pragma: no cover
    """``merged_forward`` run backwards: ``go[n_cols, n_rows]`` (inf but at the
    destination, in) each node's cheapest cost to the destination."""
    n_cols, n_rows = go.shape
    for k in range(n_cols - 1, 0, -1):
        w = scale[k]
        for f in range(span.size):
            s, off = span[f], offset[f]
            if s > k:
                continue
            j0, j1 = max(0, off), min(n_rows, n_rows + off)
            here, t, own = go[k, j0:j1], merged[k, f, j0:j1], go[k - s, j0 - off:j1 - off]
            for q in range(j1 - j0):
                v = here[q] + np.float64(t[q]) * w
                own[q] = v if v < own[q] else own[q]


@njit(cache=True, nogil=True)
def pass_bound(first_cost, first_go, before, after, limit, go):  # pragma: no cover
    """The cost to go of a bounded mass pass (``fuel_costs.mass_pass_bound``):
    ``go[l, k, j] = after[k] * first_go[k, j]`` where ``before[k] * first_cost[l, k, j]``
    plus that is at most ``limit``, inf elsewhere; ``go`` and ``first_cost`` have the same
    levels (one: a bound for every level)."""
    n_lev, n_cols, n_rows = go.shape
    for k in range(n_cols):
        for lev in range(n_lev):
            c = first_cost[lev, k]
            g, out = first_go[k], go[lev, k]
            for j in range(n_rows):
                rest = after[k] * g[j]
                out[j] = rest if before[k] * c[j] + rest <= limit else np.inf
