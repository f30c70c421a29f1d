"""The fine planning grid, its link geometry, and Shepard interpolation onto it (eq. 1)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np
import numpy.typing as npt

from interval_planner import _kernels
from interval_planner.errors import ParameterError
from interval_planner.geodesy import EARTH_RADIUS_M, great_circle_distance_m, initial_bearing_rad

__all__ = ['EARTH_MODELS', 'LinkGeometry', 'PlanningGrid', 'ShepardWeights']

#: Figures of the earth for the link geometry (``LinkGeometry(earth=...)``).
EARTH_MODELS = ('sphere', 'wgs84')

#: Two positions closer than this fraction of a grid step are the same node.
_SNAP = 1e-9


def _axis(first_deg: float, last_deg: float, step_deg: float) -> np.ndarray:
    n = int(np.floor((last_deg - first_deg) / step_deg + _SNAP)) + 1
    return first_deg + step_deg * np.arange(n)


@dataclass(frozen=True)
class PlanningGrid:
    """A regular lat/lon planning grid: rows are latitudes, columns are meridians.

    The paper's grid is ``PlanningGrid(30, 70, -90, 10, 0.05, 0.25)``: 801 rows x 401 columns.
    """

    lat_min_deg: float
    lat_max_deg: float
    lon_min_deg: float
    lon_max_deg: float
    #: Row and column spacing [deg].
    dlat_deg: float = 0.05
    dlon_deg: float = 0.25

    def __post_init__(self):
        for name in ('dlat_deg', 'dlon_deg'):
            step = getattr(self, name)
            if not np.isfinite(step) or step <= 0:
                raise ParameterError(f'{name}={step}, expected a step > 0 deg')
        if not self.lat_min_deg < self.lat_max_deg:
            raise ParameterError(
                f'latitudes {self.lat_min_deg}..{self.lat_max_deg}, expected min < max')
        if not self.lon_min_deg < self.lon_max_deg:
            raise ParameterError(
                f'longitudes {self.lon_min_deg}..{self.lon_max_deg}, expected min < max')
        if self.lat.size < 2 or self.lon.size < 2:
            raise ParameterError(
                f'grid of {self.lat.size} x {self.lon.size} nodes, expected at least 2 x 2 '
                f'(steps {self.dlat_deg} x {self.dlon_deg} deg over the area)')

    @cached_property
    def lat(self) -> np.ndarray:
        """Row latitudes [deg], increasing."""
        return _axis(self.lat_min_deg, self.lat_max_deg, self.dlat_deg)

    @cached_property
    def lon(self) -> np.ndarray:
        """Column longitudes [deg], increasing."""
        return _axis(self.lon_min_deg, self.lon_max_deg, self.dlon_deg)

    @property
    def shape(self) -> tuple[int, int]:
        """(n_rows, n_cols)."""
        return self.lat.size, self.lon.size

    def node(self, lat_deg: float, lon_deg: float, what: str) -> tuple[int, int]:
        """(row, col) of the node nearest to a position; ``what`` names it in errors."""
        lat, lon = self.lat, self.lon
        row = int(np.rint((lat_deg - lat[0]) / self.dlat_deg))
        col = int(np.rint((lon_deg - lon[0]) / self.dlon_deg))
        if not (0 <= row < lat.size and 0 <= col < lon.size):
            raise ParameterError(
                f'{what} ({lat_deg:g}, {lon_deg:g}) lies outside the planning grid '
                f'{lat[0]:g}..{lat[-1]:g} N, {lon[0]:g}..{lon[-1]:g} E')
        return row, col


class LinkGeometry:
    """Length and bearing of every link family, once per grid (they depend on the
    destination row, the column span and the row offset only).

    The paper's stencil (``span=1``) links a node to the rows within +-K of it in the next
    column. A richer stencil (``span`` = S > 1) adds links that skip columns: for each span
    s = 2..S, the row offsets o with |o| <= ``slope`` * s and gcd(|o|, s) = 1 (the new
    headings, not repeats of shorter links), which refines the headings near the grid's
    main direction where the one-column stencil is coarsest.

    Attributes ``dist_m``, ``cos_b``, ``sin_b`` have shape ``(F, n_rows)``: family f is the
    link from row ``j - offset[f]`` of column ``k - span[f]`` to row ``j`` of column k.
    Entries whose origin row is off the grid hold 0 and are never read.

    ``earth`` is the figure of the earth: ``'sphere'`` (the paper's: great circles of radius
    ``radius_m``, eqs. 2-4) or ``'wgs84'`` (geodesics on the WGS-84 ellipsoid, pyproj's
    ``Geod(ellps='WGS84').inv``: length and forward azimuth at the link's origin, latitudes
    geodetic; ``radius_m`` is then unused). Either way the tables are computed once per grid.
    """

    def __init__(self, lat_deg: np.ndarray, dlon_deg: float, fanout: int,
                 radius_m: float = EARTH_RADIUS_M, span: int = 1, slope: int = 4,
                 earth: str = 'sphere'):
        n_rows = lat_deg.size
        if not 1 <= fanout < n_rows:
            raise ParameterError(f'fan-out K={fanout}, expected 1 <= K < n_rows={n_rows}')
        if not 1 <= span <= 16:
            raise ParameterError(f'stencil span={span}, expected 1 <= span <= 16 columns')
        if slope < 1:
            raise ParameterError(f'stencil slope={slope}, expected >= 1 row per column')
        if earth not in EARTH_MODELS:
            raise ParameterError(f'earth={earth!r}, expected one of {", ".join(EARTH_MODELS)}')
        self.earth = earth
        self.fanout = fanout
        families = [(1, o) for o in range(-fanout, fanout + 1)]
        for s in range(2, span + 1):
            families += [(s, o) for o in range(-slope * s, slope * s + 1)
                         if math.gcd(abs(o), s) == 1 and abs(o) < n_rows]
        self.span = np.array([f[0] for f in families], dtype=np.int64)
        self.offset = np.array([f[1] for f in families], dtype=np.int64)
        self.family = {f: i for i, f in enumerate(families)}
        #: ``[S + 1, 2 * max |offset| + 1]``: the family of (span, offset + max |offset|),
        #: -1 where none (the lookup of :meth:`families`).
        self._family_at = np.full((int(self.span.max()) + 1,
                                   2 * int(np.abs(self.offset).max()) + 1), -1, np.int64)
        self._family_at[self.span, self.offset + int(np.abs(self.offset).max())] = np.arange(
            len(families))
        dest = np.broadcast_to(np.arange(n_rows)[None, :], (len(families), n_rows))
        src = dest - self.offset[:, None]
        valid = (src >= 0) & (src < n_rows)
        lat_src = lat_deg[np.clip(src, 0, n_rows - 1)]
        lat_dst = lat_deg[dest]
        dlon = (self.span * dlon_deg)[:, None]
        if earth == 'wgs84':
            dist, bearing = _wgs84_links(lat_src, lat_dst, dlon)
        else:
            dist = great_circle_distance_m(lat_src, 0.0, lat_dst, dlon, radius_m)
            bearing = initial_bearing_rad(lat_src, 0.0, lat_dst, dlon)
        # float32: the link-time kernel works in float32 (half the memory traffic).
        self.dist_m = np.where(valid, dist, 0.0).astype(np.float32)
        self.cos_b = np.where(valid, np.cos(bearing), 0.0).astype(np.float32)
        self.sin_b = np.where(valid, np.sin(bearing), 0.0).astype(np.float32)
        self.valid = valid
        for a in (self.dist_m, self.cos_b, self.sin_b, self.valid, self.span, self.offset):
            a.setflags(write=False)

    def families(self, steps: npt.ArrayLike, rows: npt.ArrayLike) -> np.ndarray:
        """``[n - 1]`` int64: the family of each link of a path through the sweep columns
        ``steps[n]`` and rows ``rows[n]``; ParameterError for a link the stencil lacks."""
        ds, dr = np.diff(np.asarray(steps, np.int64)), np.diff(np.asarray(rows, np.int64))
        table = self._family_at
        half = (table.shape[1] - 1) // 2
        inside = (ds >= 0) & (ds < table.shape[0]) & (np.abs(dr) <= half)
        fam = np.where(inside, table[np.where(inside, ds, 0), np.where(inside, dr + half, 0)],
                       -1)
        if np.any(fam < 0):
            q = int(np.argmax(fam < 0))
            raise ParameterError(f'a path link (columns, rows) = ({int(ds[q])}, {int(dr[q])}), '
                                 'expected one of the stencil\'s link families')
        return fam

    @property
    def n_links_per_column(self) -> int:
        """Links that end in one column (away from the grid's first columns)."""
        return int(self.valid.sum())


def _wgs84_links(lat_src: np.ndarray, lat_dst: np.ndarray,
                 dlon: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Geodesic length [m] and forward azimuth at the origin [rad, clockwise from north] on
    WGS-84 from ``(lat_src, 0)`` to ``(lat_dst, dlon)`` [deg] (broadcast; one vectorised call)."""
    from pyproj import Geod  # imported here: only the ellipsoid needs it

    lat1, lat2, lon2 = np.broadcast_arrays(lat_src, lat_dst, dlon)
    azimuth_deg, _, dist = Geod(ellps='WGS84').inv(
        np.zeros(lat1.size), lat1.ravel(), lon2.ravel(), lat2.ravel())
    return (np.asarray(dist, np.float64).reshape(lat1.shape),
            np.radians(np.asarray(azimuth_deg, np.float64)).reshape(lat1.shape))


class ShepardWeights:
    """Shepard (inverse-distance, power 1) weights of eq. (1) from a coarse grid to a fine one.

    Each fine node takes the four coarse nodes of the cell that contains it, weighted by
    ``1/d_i`` normalised (equal to eq. 1's products of the other distances). A fine node
    that coincides with a coarse node takes that node's value exactly. The distances are
    great-circle ones on the sphere of ``radius_m`` whatever the planner's ``earth`` (the
    weights of four nearby nodes change by well under 1 % on the ellipsoid).
    """

    def __init__(self, coarse_lat: np.ndarray, coarse_lon: np.ndarray, fine_lat: np.ndarray,
                 fine_lon: np.ndarray, radius_m: float = EARTH_RADIUS_M):
        self.row_cell, row_frac = self._cells(coarse_lat, fine_lat, 'latitude')
        self.col_cell, col_frac = self._cells(coarse_lon, fine_lon, 'longitude')
        corner_lat = np.stack([coarse_lat[self.row_cell + d] for d in (0, 1, 0, 1)], axis=-1)
        corner_lon = np.stack([coarse_lon[self.col_cell + d] for d in (0, 0, 1, 1)], axis=-1)
        d = great_circle_distance_m(fine_lat[None, :, None], fine_lon[:, None, None],
                                    corner_lat[None, :, :], corner_lon[:, None, :], radius_m)
        on_row = np.abs(row_frac - np.rint(row_frac)) < _SNAP
        on_col = np.abs(col_frac - np.rint(col_frac)) < _SNAP
        with np.errstate(divide='ignore', invalid='ignore'):
            inv = 1.0 / d
            weights = inv / inv.sum(axis=-1, keepdims=True)
        # Fine nodes on a coarse node: exactly that node's value (d == 0 there, or nearly).
        at_node = on_col[:, None] & on_row[None, :]
        corner = (np.rint(row_frac) > 0).astype(int)[None, :] + 2 * (
            np.rint(col_frac) > 0).astype(int)[:, None]
        exact = np.zeros_like(weights)
        np.put_along_axis(exact, corner[..., None], 1.0, axis=-1)
        self.weights = np.where(at_node[..., None], exact, weights)

    @staticmethod
    def _cells(coarse: np.ndarray, fine: np.ndarray, name: str):
        step = coarse[1] - coarse[0]
        pos = (fine - coarse[0]) / step
        if pos[0] < -_SNAP or pos[-1] > coarse.size - 1 + _SNAP:
            raise ParameterError(
                f'planning {name}s {fine[0]:g}..{fine[-1]:g} deg reach outside the wind grid '
                f'{coarse[0]:g}..{coarse[-1]:g} deg')
        cell = np.clip(np.floor(pos + _SNAP).astype(np.int64), 0, coarse.size - 2)
        return cell, pos - cell

    def apply(self, field: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """Interpolate ``field [n_lat, n_lon]`` to the fine grid: ``[n_cols, n_rows]``."""
        if out is None:
            out = np.empty((self.col_cell.size, self.row_cell.size))
        _kernels.shepard_apply(np.ascontiguousarray(field, dtype=np.float64), self.row_cell,
                               self.col_cell, self.weights, out)
        return out
