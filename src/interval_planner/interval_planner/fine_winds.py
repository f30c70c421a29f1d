"""Whole fine-grid winds, interpolated once each: what the many sweeps of a fleet on one
forecast share (:meth:`interval_planner.planner.Planner.fine_winds`)."""

from __future__ import annotations

import threading

import numpy as np

from interval_planner.grid import ShepardWeights


class FineWinds:
    """Coarse wind arrays interpolated to a planner's whole fine grid, once each: what the
    many sweeps of a fleet on one forecast share (:meth:`Planner.fine_winds`).

    Each field is ``[n_cols, n_rows]`` float32, as the sweep's winds are, so a sweep made
    from it equals :meth:`Planner.sweep_winds` without it to the bit. The cache is keyed by
    the coarse array's identity (and keeps that array alive): give it the same arrays every
    time (the intervals' fields, one view per member made once). Thread-safe.
    """

    def __init__(self, shepard: ShepardWeights):
        self._shepard = shepard
        self._fields: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        self._lock = threading.Lock()

    def __len__(self) -> int:
        return len(self._fields)

    def __call__(self, coarse: np.ndarray) -> np.ndarray:
        key = id(coarse)
        with self._lock:
            hit = self._fields.get(key)
        if hit is None:
            hit = (coarse, self._shepard.apply(coarse).astype(np.float32))
            with self._lock:
                self._fields[key] = hit
        return hit[1]
