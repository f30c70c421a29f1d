"""Figures of a plan, drawn with matplotlib's object API (no pyplot state, Agg backend).

The map is a chart: a Lambert conformal conic projection (pyproj) with standard parallels at
1/6 and 5/6 of the area's latitude span and its central meridian in the middle (an area
symmetric about the equator, where the cone would be a cylinder, gets the Mercator
projection, also conformal). Coastlines, graticule, wind and paths are all projected with it.

The area is the forecast's within ``MAP_MARGIN_DEG`` of the paths. A route across the
antimeridian is drawn in its own continuous frame (the planner's paths run on past 180), and
the forecast is brought into that frame: a global grid rolled (0..360 or -180..180 alike), a
regional one shifted by 360 deg. The band is :func:`~interval_planner.outputs.geometry.
band_polygons`: one polygon per stretch where the lower and upper paths differ.

Text from the document (request and forecast ids, source, settings) enters titles only
through :func:`~interval_planner.summary.figure_text`: one line, and no mathtext (``$``).
"""

from __future__ import annotations

from datetime import UTC, datetime
from os import PathLike
from types import SimpleNamespace
from typing import IO, Any

import numpy as np
import numpy.typing as npt
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import PolyCollection
from matplotlib.figure import Figure
from pyproj import Proj
from pyproj.exceptions import CRSError

from interval_planner.geodesy import EARTH_RADIUS_M
from interval_planner.outputs.coastlines import coastlines
from interval_planner.outputs.geometry import band_polygons, path_lonlat
from interval_planner.outputs.isa import flight_level
from interval_planner.summary import doc_value, figure_text, hours_minutes, position_value

__all__ = ['ChartProjection', 'format_lat', 'format_lon', 'map_figure', 'times_figure']

STYLE = {
    'lower': {'color': '#c0392b', 'lw': 2.2, 'ls': '-', 'label': 'lower path (T_lo)'},
    'upper': {'color': '#7b241c', 'lw': 2.2, 'ls': '--', 'label': 'upper path (T_hi)'},
    'mean': {'color': '#1f4e9e', 'lw': 1.8, 'ls': '-', 'label': 'mean-wind path'},
    'no_wind': {'color': 'black', 'lw': 1.5, 'ls': ':', 'label': 'no-wind path'},
}


def format_lon(lon_deg: float) -> str:
    """A chart longitude label: ``-80 -> '80W'``, ``10 -> '10E'``, ``0 -> '0'``, ``190 ->
    '170W'``."""
    lon = (float(lon_deg) + 180.0) % 360.0 - 180.0
    value = abs(lon)
    text = f'{value:.0f}' if value == round(value) else f'{value:g}'
    if value == 0 or value == 180:
        return text
    return text + ('E' if lon > 0 else 'W')


def format_lat(lat_deg: float) -> str:
    """A chart latitude label: ``40 -> '40N'``, ``-12.5 -> '12.5S'``, ``0 -> '0'``."""
    value = abs(float(lat_deg))
    text = f'{value:.0f}' if value == round(value) else f'{value:g}'
    return text if value == 0 else text + ('N' if lat_deg > 0 else 'S')


class ChartProjection:
    """The conformal projection of a lat/lon area, on a sphere of ``radius_m``.

    Lambert conformal conic with standard parallels at 1/6 and 5/6 of the latitude span and
    the central meridian in the middle of the longitudes; Mercator where the two standard
    parallels are opposite (an area symmetric about the equator).
    """

    def __init__(self, lat_min_deg: float, lat_max_deg: float, lon_min_deg: float,
                 lon_max_deg: float, radius_m: float = EARTH_RADIUS_M):
        span = lat_max_deg - lat_min_deg
        self.lat_1 = lat_min_deg + span / 6.0
        self.lat_2 = lat_min_deg + 5.0 * span / 6.0
        self.lon_0 = 0.5 * (lon_min_deg + lon_max_deg)
        lat_0 = 0.5 * (lat_min_deg + lat_max_deg)
        try:
            if abs(self.lat_1 + self.lat_2) < 1e-6:
                raise CRSError('standard parallels opposite')
            self.proj = Proj(proj='lcc', lat_1=self.lat_1, lat_2=self.lat_2, lat_0=lat_0,
                             lon_0=self.lon_0, R=radius_m)
            self.name = (f'Lambert conformal conic, standard parallels '
                         f'{format_lat(round(self.lat_1, 1))} and '
                         f'{format_lat(round(self.lat_2, 1))}, central meridian '
                         f'{format_lon(round(self.lon_0, 1))}')
        except CRSError:
            self.proj = Proj(proj='merc', lon_0=self.lon_0, R=radius_m)
            self.name = f'Mercator, central meridian {format_lon(round(self.lon_0, 1))}'

    def __call__(self, lon_deg: npt.ArrayLike,
                 lat_deg: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """Projected (x, y) [m] of longitudes and latitudes [deg] (any shapes that broadcast)."""
        lon, lat = np.broadcast_arrays(np.asarray(lon_deg, float), np.asarray(lat_deg, float))
        x, y = self.proj(lon, lat)
        return np.asarray(x), np.asarray(y)

    def inverse(self, x_m: npt.ArrayLike, y_m: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """(lon, lat) [deg] of projected points [m]; lon near the central meridian."""
        lon, lat = self.proj(np.asarray(x_m, float), np.asarray(y_m, float), inverse=True)
        lon = self.lon_0 + (np.asarray(lon) - self.lon_0 + 180.0) % 360.0 - 180.0
        return lon, np.asarray(lat)

    def vectors(self, lon_deg: np.ndarray, lat_deg: np.ndarray, east: np.ndarray,
                north: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """East/north vector components turned into the projected plane's x/y (conformal: a
        rotation by the local convergence of the meridians)."""
        x, y = self(lon_deg, lat_deg)
        xn, yn = self(lon_deg, np.asarray(lat_deg) + 0.01)
        dx, dy = xn - x, yn - y
        norm = np.hypot(dx, dy)
        nx, ny = dx / norm, dy / norm  # local north; east is north turned clockwise
        return east * ny + north * nx, -east * nx + north * ny


def _clip(poly: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Sutherland-Hodgman clipping of a closed (lon, lat) polygon to a box."""
    if (poly.min(axis=0) >= lo).all() and (poly.max(axis=0) <= hi).all():
        return poly
    for axis in (0, 1):
        for bound, keep in ((lo[axis], np.greater_equal), (hi[axis], np.less_equal)):
            if poly.shape[0] == 0:
                return poly
            nxt = np.roll(poly, -1, axis=0)
            inside, inside_next = keep(poly[:, axis], bound), keep(nxt[:, axis], bound)
            step = nxt[:, axis] - poly[:, axis]
            moves = step != 0  # only edges that cross the bound are cut, and those move
            t = np.where(moves, bound - poly[:, axis], 0.0) / np.where(moves, step, 1.0)
            cut = poly + t[:, None] * (nxt - poly)
            candidates = np.stack([cut, nxt], axis=1)  # per edge: crossing, then its end
            mask = np.stack([inside != inside_next, inside_next], axis=1)
            poly = candidates[mask]
    return poly


def _crossings(u: np.ndarray, v: np.ndarray, edge: float) -> list[float]:
    """Values of ``v`` where the polyline (u, v) crosses ``u = edge``."""
    d = u - edge
    out = []
    for i in np.nonzero(np.sign(d[:-1]) * np.sign(d[1:]) <= 0)[0]:
        if d[i] == d[i + 1]:
            continue
        t = d[i] / (d[i] - d[i + 1])
        out.append(float(v[i] + t * (v[i + 1] - v[i])))
    return out


def _graticule(ax, proj: ChartProjection, view, window) -> None:
    """Meridians and parallels, labelled where they leave the frame (80W, 40N)."""
    (x0, x1, y0, y1), (lon_lo, lon_hi, lat_lo, lat_hi) = view, window
    lon_step = 10.0 if lon_hi - lon_lo > 40 else 5.0
    lat_step = 10.0 if lat_hi - lat_lo > 30 else 5.0
    ticks: dict[str, list[tuple[float, str]]] = {'bottom': [], 'top': [], 'left': [],
                                                 'right': []}
    lats = np.linspace(max(lat_lo, -89.0), min(lat_hi, 89.0), 400)
    for lon in np.arange(np.ceil(lon_lo / lon_step), np.floor(lon_hi / lon_step) + 1) * lon_step:
        x, y = proj(np.full_like(lats, lon), lats)
        ax.plot(x, y, color='#7f8c8d', lw=0.5, alpha=0.7, zorder=2.5)
        for side, edge in (('bottom', y0), ('top', y1)):
            ticks[side] += [(c, format_lon(lon)) for c in _crossings(y, x, edge) if x0 <= c <= x1]
    lons = np.linspace(lon_lo, lon_hi, 800)
    for lat in np.arange(np.ceil(lat_lo / lat_step), np.floor(lat_hi / lat_step) + 1) * lat_step:
        if abs(lat) >= 90:
            continue
        x, y = proj(lons, np.full_like(lons, lat))
        ax.plot(x, y, color='#7f8c8d', lw=0.5, alpha=0.7, zorder=2.5)
        for side, edge in (('left', x0), ('right', x1)):
            ticks[side] += [(c, format_lat(lat)) for c in _crossings(x, y, edge) if y0 <= c <= y1]
    gap = {'bottom': 0.045 * (x1 - x0), 'top': 0.045 * (x1 - x0), 'left': 0.05 * (y1 - y0),
           'right': 0.05 * (y1 - y0)}  # labels closer than this to the last one are dropped
    for side in ticks:
        kept: list[tuple[float, str]] = []
        for c, text in sorted(ticks[side]):
            if not kept or c - kept[-1][0] >= gap[side]:
                kept.append((c, text))
        ticks[side] = kept
    for side, axis in (('bottom', ax.xaxis), ('left', ax.yaxis)):
        axis.set_ticks([c for c, _ in ticks[side]], [t for _, t in ticks[side]])
    top, right = ax.secondary_xaxis('top'), ax.secondary_yaxis('right')
    top.set_xticks([c for c, _ in ticks['top']], [t for _, t in ticks['top']])
    right.set_yticks([c for c, _ in ticks['right']], [t for _, t in ticks['right']])
    for a in (ax, top, right):
        a.tick_params(labelsize=8, length=3)


#: Margin of the map around the paths where the forecast covers more [deg].
MAP_MARGIN_DEG = 10.0
#: Rows of the forecast drawn at most this far from the equator [deg] (a conformal chart
#: has no room for the poles).
MAP_MAX_LAT_DEG = 80.0


def _paths(doc: dict) -> dict[str, np.ndarray]:
    """Every path of ``doc`` as continuous (lon, lat) in the lower path's frame (a route
    across the antimeridian runs on past 180), by name; members as ``member <i>``."""
    reference = doc['lower']['path'][0][1]
    out = {name: path_lonlat(doc[name]['path'], reference) for name in STYLE}
    for i, member in enumerate(doc.get('members', [])):
        out[f'member {i}'] = path_lonlat(member['path'], reference)
    return out


def _chart_wind(wind: Any, box: tuple[float, float, float, float]) -> Any:
    """The part of ``wind`` (lat_deg, lon_deg, east_mps, north_mps) in ``box`` (lat0, lat1,
    lon0, lon1) [deg], its longitudes moved into the box's frame: a global grid is rolled to
    run on across 180 (or 0) where the box does, a regional one shifted by 360 deg where
    that brings it nearer. None where fewer than 2 x 2 nodes fall inside."""
    lat0, lat1, lon0, lon1 = box
    lat, lon = np.asarray(wind.lat_deg, float), np.asarray(wind.lon_deg, float)
    east, north = np.asarray(wind.east_mps, float), np.asarray(wind.north_mps, float)
    centre = 0.5 * (lon0 + lon1)
    step = float(np.median(np.diff(lon))) if lon.size > 1 else 360.0
    if lon[-1] - lon[0] + step >= 360.0 - 1e-6:  # global: roll into [centre - 180, + 180)
        frame = centre - 180.0 + (lon - (centre - 180.0)) % 360.0
        order = np.argsort(frame, kind='stable')
        lon, east, north = frame[order], east[:, order], north[:, order]
    else:
        lon = lon + 360.0 * np.round((centre - 0.5 * (lon[0] + lon[-1])) / 360.0)
    rows = np.nonzero((lat >= lat0) & (lat <= lat1) & (np.abs(lat) <= MAP_MAX_LAT_DEG))[0]
    cols = np.nonzero((lon >= lon0) & (lon <= lon1))[0]
    if rows.size < 2 or cols.size < 2:
        return None
    rows, cols = np.arange(rows[0], rows[-1] + 1), np.arange(cols[0], cols[-1] + 1)
    return SimpleNamespace(lat_deg=lat[rows], lon_deg=lon[cols],
                           east_mps=east[np.ix_(rows, cols)],
                           north_mps=north[np.ix_(rows, cols)])


def _extent(paths: dict[str, np.ndarray], wind: Any):
    """The map's area (lat0, lat1, lon0, lon1) [deg] and the wind drawn on it: the
    forecast's area within ``MAP_MARGIN_DEG`` of the paths, or without a forecast (or one
    that misses the paths) 3 deg around them."""
    pts = np.concatenate(list(paths.values()))
    lon_min, lat_min = pts.min(axis=0)
    lon_max, lat_max = pts.max(axis=0)
    if wind is not None:
        wind = _chart_wind(wind, (lat_min - MAP_MARGIN_DEG, lat_max + MAP_MARGIN_DEG,
                                  lon_min - MAP_MARGIN_DEG, lon_max + MAP_MARGIN_DEG))
    if wind is not None:
        return (wind.lat_deg[0], wind.lat_deg[-1], wind.lon_deg[0], wind.lon_deg[-1]), wind
    return (max(lat_min - 3, -MAP_MAX_LAT_DEG), min(lat_max + 3, MAP_MAX_LAT_DEG),
            lon_min - 3, lon_max + 3), None


def _edges(axis: np.ndarray) -> np.ndarray:
    mid = 0.5 * (axis[1:] + axis[:-1])
    return np.concatenate([[axis[0] - (mid[0] - axis[0])], mid,
                           [axis[-1] + (axis[-1] - mid[-1])]])


def _utc(text: str) -> str:
    """An ISO 8601 time as ``2016-01-09 00:00 UTC`` (as given where its zone is unknown)."""
    when = datetime.fromisoformat(text)
    return when.isoformat() if when.tzinfo is None else \
        when.astimezone(UTC).strftime('%Y-%m-%d %H:%M UTC')


def _forecast_line(doc: dict) -> str:
    f = doc.get('forecast') or {}
    parts = [f"forecast {figure_text(doc['forecast_id'])}"
             + (f" ({figure_text(f['source'])})" if f.get('source') else '')]
    settings = doc.get('settings') or {}
    times = settings.get('valid_times') or []
    if settings.get('time_model') == 'in_time' and len(times) > 1:
        parts.append(f'valid {_utc(times[0])} .. {_utc(times[-1])} ({len(times)} steps), '
                     f"departure {_utc(settings['departure_time'])}, planned in time")
    elif f.get('valid_time'):
        parts.append('valid ' + _utc(f['valid_time']))
    runs = sorted({p['run'] for p in f.get('provenance') or () if p.get('run')})
    if len(runs) == 1:
        parts.append(f'run {_utc(runs[0])}')
    elif runs:  # analyses, or steps of several runs
        parts.append(f'{len(runs)} runs {_utc(runs[0])} .. {_utc(runs[-1])}')
    level = f.get('level_pa')
    if level is not None:
        try:
            parts.append(f'{level / 100:g} hPa (FL{flight_level(level):03d})')
        except ValueError:
            parts.append(f'{level / 100:g} hPa')
    return '; '.join(parts)


def map_figure(doc: dict, wind: Any = None, path: str | PathLike[str] | IO | None = None,
               fmt: str | None = None,
               dpi: float = 100.0) -> Figure:
    """The paper's figures 10-13 in one chart: wind, members, the interval band and paths.

    Parameters
    ----------
    doc : dict
        A TrajectoryInterval document with status ok.
    wind : MeanWind, optional
        Adds the ensemble-mean wind as speed shading and arrows; without it the map shows the
        paths on coastlines, around the paths.
    path : path, optional
        Where to save the figure.
    fmt : str, optional
        Its format (default from the file name).
    dpi : float
        Resolution [dots per inch]; the figure is 12 x 7.2 in (1200 x 720 px at 100).
    """
    paths = _paths(doc)
    (lat0, lat1, lon0, lon1), wind = _extent(paths, wind)
    radius = doc['settings'].get('earth_radius_m', EARTH_RADIUS_M)
    proj = ChartProjection(lat0, lat1, lon0, lon1, radius)
    fig = Figure(figsize=(12, 7.2), dpi=dpi, layout='constrained')
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    ax.set_facecolor('#eef3f8')
    # The frame: the projected area and a margin for markers on its edge.
    blon = np.concatenate([np.linspace(lon0, lon1, 200), np.full(100, lon1),
                           np.linspace(lon1, lon0, 200), np.full(100, lon0)])
    blat = np.concatenate([np.full(200, lat0), np.linspace(lat0, lat1, 100),
                           np.full(200, lat1), np.linspace(lat1, lat0, 100)])
    bx, by = proj(blon, blat)
    pad = 0.015 * max(bx.max() - bx.min(), by.max() - by.min())
    view = (bx.min() - pad, bx.max() + pad, by.min() - pad, by.max() + pad)
    fx = np.concatenate([np.linspace(view[0], view[1], 100), np.full(100, view[1]),
                         np.linspace(view[1], view[0], 100), np.full(100, view[0])])
    fy = np.concatenate([np.full(100, view[2]), np.linspace(view[2], view[3], 100),
                         np.full(100, view[3]), np.linspace(view[3], view[2], 100)])
    flon, flat = proj.inverse(fx, fy)
    window = (max(flon.min() - 2, proj.lon_0 - 179), min(flon.max() + 2, proj.lon_0 + 179),
              max(flat.min() - 2, -90.0), min(flat.max() + 2, 90.0))
    if wind is not None:
        speed = np.hypot(wind.east_mps, wind.north_mps)
        ex, ey = proj(*np.meshgrid(_edges(wind.lon_deg), _edges(wind.lat_deg)))
        mesh = ax.pcolormesh(ex, ey, speed, shading='flat', cmap='YlGnBu',
                             zorder=0, edgecolors='none', antialiased=False)
        fig.colorbar(mesh, ax=ax, shrink=0.8, pad=0.01,
                     label='ensemble-mean wind speed [m/s]')
        step = max(1, int(round(max(wind.lat_deg.size, wind.lon_deg.size) / 25)))
        qlon, qlat = np.meshgrid(wind.lon_deg[::step], wind.lat_deg[::step])
        qx, qy = proj(qlon, qlat)
        qu, qv = proj.vectors(qlon, qlat, wind.east_mps[::step, ::step],
                              wind.north_mps[::step, ::step])
        ax.quiver(qx, qy, qu, qv, color='#34495e', alpha=0.7, width=0.0018, scale=1500,
                  zorder=1)
    lo, hi = np.array([window[0], window[2]]), np.array([window[1], window[3]])
    land = []
    for poly in coastlines(window[2], window[3], window[0], window[1]):
        clipped = _clip(poly, lo, hi)
        if clipped.shape[0] >= 3:
            land.append(np.column_stack(proj(clipped[:, 0], clipped[:, 1])))
    ax.add_collection(PolyCollection(land, facecolors='#d9d2c3', edgecolors='#6e6a60',
                                     linewidths=0.6, alpha=0.55 if wind is not None else 1.0,
                                     zorder=2), autolim=False)
    _graticule(ax, proj, view, window)
    members = doc.get('members', [])
    for i in range(len(members)):
        p = paths[f'member {i}']
        ax.plot(*proj(p[:, 0], p[:, 1]), color='#5d6d7e', lw=0.6, alpha=0.55, zorder=3,
                label=f'member paths ({len(members)})' if i == 0 else None)
    band = band_polygons(paths['lower'], paths['upper'])
    for i, polygon in enumerate(band.geoms):  # one per stretch where the paths differ
        ring = np.asarray(polygon.exterior.coords)
        ax.fill(*proj(ring[:, 0], ring[:, 1]), color='#e74c3c', alpha=0.25, lw=0, zorder=4,
                label='trajectory interval band' if i == 0 else None)
    for name, style in STYLE.items():
        p = paths[name]
        t = doc[name]['time_s']
        ax.plot(*proj(p[:, 0], p[:, 1]), color=style['color'], lw=style['lw'], ls=style['ls'],
                zorder=5, label=f"{style['label']}: {t:.0f} s ({hours_minutes(t)})")
    (olon, olat), (dlon, dlat) = paths['lower'][0], paths['lower'][-1]
    ax.plot(*proj([olon], [olat]), 'o', ms=9, color='#27ae60', mec='black', zorder=6,
            label='origin')
    ax.plot(*proj([dlon], [dlat]), 's', ms=9, color='#f39c12', mec='black', zorder=6,
            label='destination')
    ax.set_xlim(view[0], view[1])
    ax.set_ylim(view[2], view[3])
    ax.set_aspect('equal')
    s = doc['settings']
    speed = (f"{figure_text(s.get('aircraft') or '')} Mach {s['mach']:g}".strip()
             if s.get('plan_3d') and isinstance(s.get('mach'), int | float)
             else f"TAS {s['tas_kt']:.0f} kt")
    title = (f"Trajectory interval {figure_text(doc['request_id'])}: "
             f"{position_value(s['origin_deg'], figure_text)} -> "
             f"{position_value(s['destination_deg'], figure_text)}, {speed}, "
             f"{doc_value(s['quantifier'], figure_text)} intervals"
             + (f" (c = {s['grey_c']:g})" if s.get('grey_c') is not None else '')
             + '\n' + _forecast_line(doc))
    fig.suptitle(title, fontsize=10)
    fig.legend(loc='outside right lower', fontsize=8, framealpha=0.9)
    caption = (f"T_lo = {doc['lower']['time_s']:.0f} s, "
               f"T_hi = {doc['upper']['time_s']:.0f} s")
    if 'coverage' in doc:
        c = doc['coverage']
        caption += f"; {c['members_inside']} of {c['members']} member times in [T_lo, T_hi]"
    if wind is None:
        caption += '; wind field not available for this map'
    caption += f'\n{proj.name}'
    fig.supxlabel(caption, fontsize=9)
    if path is not None:
        fig.savefig(path, format=fmt)
    return fig


def times_figure(doc: dict, path: str | PathLike[str] | IO | None = None, fmt: str | None = None,
                 dpi: float = 100.0) -> Figure:
    """Member flight times against the trajectory interval [T_lo, T_hi].

    ``dpi``: resolution [dots per inch] of the 9 x 4.8 in figure (900 x 480 px at 100).
    """
    fig = Figure(figsize=(9, 4.8), dpi=dpi, layout='constrained')
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    t_lo, t_hi = doc['lower']['time_s'] / 3600, doc['upper']['time_s'] / 3600
    members = doc.get('members', [])
    n = max(len(members), 1)
    ax.axhspan(t_lo, t_hi, color='#e74c3c', alpha=0.2,
               label=f'[T_lo, T_hi] = [{hours_minutes(t_lo * 3600)}, '
                     f'{hours_minutes(t_hi * 3600)}]')
    ax.axhline(doc['mean']['time_s'] / 3600, color=STYLE['mean']['color'], lw=1.5,
               label=f"mean-wind path {hours_minutes(doc['mean']['time_s'])}")
    ax.axhline(doc['no_wind']['time_s'] / 3600, color='black', ls=':', lw=1.5,
               label=f"no-wind path {hours_minutes(doc['no_wind']['time_s'])}")
    if members:
        times = np.array([m['time_s'] for m in members]) / 3600
        order = np.argsort(times)
        inside = (times >= t_lo) & (times <= t_hi)
        rank = np.empty(times.size, int)
        rank[order] = np.arange(times.size)
        ax.plot(rank[inside] + 1, times[inside], 'o', color='#1e8449', ms=5,
                label=f'member inside ({int(inside.sum())})')
        if (~inside).any():
            ax.plot(rank[~inside] + 1, times[~inside], 'x', color='#c0392b', ms=7, mew=2,
                    label=f'member outside ({int((~inside).sum())})')
    ax.set_xlim(0, n + 1)
    ax.set_xlabel('members, sorted by flight time')
    ax.set_ylabel('flight time [h]')
    ax.set_title('Member times against the trajectory interval '
                 f"({figure_text(doc['forecast_id'])})",
                 fontsize=10)
    ax.legend(fontsize=8, loc='center right', framealpha=0.9)
    ax.grid(alpha=0.3)
    if path is not None:
        fig.savefig(path, format=fmt)
    return fig
