"""KML 2.2 for Google Earth, written with simplekml: paths, filed points, the interval band.

The document holds, in folders:

- ``Paths``: the lower, upper, mean-wind and no-wind paths as LineStrings (every node of the
  plan, coordinates ``lon,lat``, ``lon,lat,alt`` for a 3-D plan), each with its flight time
  in the description; a path that crosses the antimeridian is a MultiGeometry of its
  LineStrings cut at 180;
- ``Trajectory interval band``: the area between the lower and the upper path, semi-
  transparent: a MultiGeometry of valid Polygons, one per stretch where the paths differ, cut
  at 180 (:mod:`~interval_planner.outputs.geometry`); no Placemark where the paths coincide
  all the way (the folder's description says so);
- one folder per filed route (``Filed route: lower`` ...): its Item 15 and each significant
  point as a Placemark with its EET and ETO in the description;
- ``Origin`` and ``Destination`` Points.

Longitudes are written in -180..180, as KML requires, and geometries are cut at 180, as in
the GeoJSON.

A 3-D plan (paths with ``altitude_m``): the paths' coordinates are ``lon,lat,alt``, the
altitude the node's ``altitude_m`` [m] (the ISA pressure altitude of its flight level), with
``altitudeMode`` ``absolute`` (above mean sea level; OGC KML 2.2, kml:altitudeModeEnumType),
so Google Earth draws each path at its levels (``tessellate`` is left out: KML applies it only
to lines clamped to the ground); a cut at 180 interpolates the altitude with the latitude.
Each filed point is a Point at the altitude of the level flown just past it (the level of
its waypoint row), ``absolute`` as well. The band, the origin and the destination stay on the
ground (the band lies between paths at different levels; the paths may leave the origin at
different levels, which the origin's and destination's descriptions give). A 2-D plan's KML
is as it was: no ``altitudeMode`` (KML's default, ``clampToGround``, which ignores the
altitude simplekml writes, 0) and tessellated lines.

Text from the document is data: names carry it :func:`~interval_planner.summary.printable`
(no control character, which XML 1.0 does not allow), descriptions, which Google Earth shows
as HTML, also HTML-escaped (``<script>`` is shown, not run). simplekml's own escaping is off
(:meth:`simplekml.Kml.parsetext`): it passes ``<![CDATA[...]]>`` and what follows it through
unescaped, so every name and description is XML-escaped here instead.
"""

from __future__ import annotations

import html
from datetime import datetime
from os import PathLike
from pathlib import Path
from xml.sax.saxutils import escape

import simplekml

from interval_planner.outputs import profile
from interval_planner.outputs.exports import band_pieces, endpoint_levels, line_pieces
from interval_planner.outputs.flightplan import FlightPlan, waypoint_rows
from interval_planner.outputs.geometry import polygon_rings, wrap_lon
from interval_planner.summary import hours_minutes, printable

__all__ = ['KML_NAMESPACE', 'to_kml', 'write_kml']

KML_NAMESPACE = 'http://www.opengis.net/kml/2.2'

#: Line colours (rrggbb, as the map) and widths [px] of the paths.
_STYLE = {'lower': ('c0392b', 3), 'upper': ('7b241c', 3), 'mean': ('1f4e9e', 2),
          'no_wind': ('000000', 2)}
_LABEL = {'lower': 'lower path (T_lo)', 'upper': 'upper path (T_hi)',
          'mean': 'mean-wind path', 'no_wind': 'no-wind path'}
#: Band fill: the map's interval red at about 30 % opacity (KML colours are aabbggrr).
_BAND_COLOUR = simplekml.Color.changealphaint(77, simplekml.Color.hex('e74c3c'))


def _lon180(lon_deg: float) -> float:
    return wrap_lon(lon_deg)


def _tuples(points: list[list[float]]) -> list[tuple[float, ...]]:
    """KML coordinates: ``(lon, lat)``, or ``(lon, lat, alt)`` for points with an altitude."""
    return [tuple(float(v) for v in point) for point in points]


def _absolute(geometry: simplekml.LineString | simplekml.Point) -> None:
    """Put a geometry with altitudes at them: ``altitudeMode`` ``absolute`` (above mean sea
    level), written before ``coordinates`` as the KML 2.2 schema orders a Point's and a
    LineString's children (simplekml's Point writes its coordinates first)."""
    geometry.altitudemode = simplekml.AltitudeMode.absolute
    geometry._kml.move_to_end('coordinates')  # noqa: SLF001 (simplekml has no public way)


def _point_altitudes(plan: FlightPlan, path: dict) -> list[float | None]:
    """The altitude [m] of each filed point of a 3-D path: the ``altitude_m`` of the level
    flown just past it, by the rule of its waypoint row's ``flight_level``
    (:func:`~interval_planner.outputs.profile.waypoint_rows_3d`); None without altitudes."""
    altitude = path.get('altitude_m')
    if altitude is None:
        return [None] * len(plan.fixes)
    lon = [float(p[1]) for p in path['path']]
    last = len(plan.fixes) - 1
    return [float(altitude[-1]) if i == last
            else float(profile.level_after(lon, altitude, fix.lon_deg))
            for i, fix in enumerate(plan.fixes)]


def _text(value: object) -> str:
    """A name: printable and XML-escaped (simplekml's escaping is off)."""
    return escape(printable(value))


def _html(value: object) -> str:
    """A document's string in a description (HTML): printable, HTML-escaped (to be
    XML-escaped with the rest of the description by :func:`_text`)."""
    return html.escape(printable(value), quote=False)


def to_kml(doc: dict, plans: dict[str, FlightPlan] | None = None,
           departure: datetime | None = None) -> simplekml.Kml:
    """The KML document of a TrajectoryInterval document.

    Parameters
    ----------
    doc : dict
        A TrajectoryInterval document with status ok.
    plans : dict of str to FlightPlan, optional
        Filed routes by path name (lower, upper, mean, no_wind), for the point folders.
    departure : datetime, optional
        Departure time (timezone-aware), for the ETO of each point.
    """
    kml = simplekml.Kml(name=_text(f"Trajectory interval {printable(doc['request_id'])}"))
    kml.parsetext(False)  # names and descriptions are escaped here (_text)
    kml.document.description = _text(f"forecast {_html(doc['forecast_id'])}; T_lo = "
                                     f"{doc['lower']['time_s']:.0f} s, T_hi = "
                                     f"{doc['upper']['time_s']:.0f} s")
    paths = kml.newfolder(name=_text('Paths'))
    reference = doc['lower']['path'][0][1]
    for name, (colour, width) in _STYLE.items():
        p = doc[name]
        pieces = line_pieces(p, reference, name)
        three_d_line = len(pieces[0][0]) == 3
        if len(pieces) == 1:
            line = paths.newlinestring(name=_text(name), coords=_tuples(pieces[0]))
            lines = [line]
        else:  # across the antimeridian: one LineString per side
            line = paths.newmultigeometry(name=_text(name))
            lines = [line.newlinestring(coords=_tuples(piece)) for piece in pieces]
        for geometry in lines:
            if three_d_line:
                _absolute(geometry)
            else:
                geometry.tessellate = 1
        line.description = _text(f"{_LABEL[name]}: {p['time_s']:.0f} s "
                                 f"({hours_minutes(p['time_s'])}), "
                                 f"{p['distance_m'] / 1000:.0f} km")
        line.style.linestyle.color = simplekml.Color.hex(colour)
        line.style.linestyle.width = width
    band = kml.newfolder(name=_text('Trajectory interval band'))
    polygons = band_pieces(doc)
    if not polygons:
        band.description = _text('the lower and upper paths coincide: the band has no area')
    else:
        shape = band.newmultigeometry(name=_text('band between the lower and upper paths'))
        for polygon in polygons:
            outer, *inner = polygon_rings(polygon)
            piece = shape.newpolygon(outerboundaryis=_tuples(outer),
                                     innerboundaryis=[_tuples(r) for r in inner])
            piece.tessellate = 1
        shape.style.polystyle.color = _BAND_COLOUR
        shape.style.linestyle.color = simplekml.Color.changealphaint(
            160, simplekml.Color.hex('c0392b'))
    three_d = profile.is_3d(doc)
    block = profile.block_fuel_kg(doc) if three_d else None
    for name, plan in (plans or {}).items():
        folder = kml.newfolder(name=_text(f'Filed route: {name}'))
        folder.description = _text(plan.item15)
        rows = (profile.waypoint_rows_3d(plan, doc[name], block, departure) if three_d
                else waypoint_rows(plan, departure))
        heights = _point_altitudes(plan, doc[name])
        for row, height in zip(rows, heights, strict=True):
            at = (_lon180(row['lon_deg']), row['lat_deg'])
            point = folder.newpoint(name=_text(row['point']),
                                    coords=[at if height is None else (*at, height)])
            if height is not None:
                _absolute(point)
            text = f"EET {row['eet']}"
            if row['eto_utc']:
                text += f"; ETO {row['eto_utc']}"
            if row['leg_nm'] != '':
                text += f"; leg {row['leg_nm']} NM, {row['leg_time']}"
                if row['tailwind_kt'] != '':  # a 3-D plan's legs have no one wind
                    text += (f", tailwind {row['tailwind_kt']} kt, crosswind "
                             f"{row['crosswind_kt']} kt")
            if three_d:
                text += f"; FL{row['flight_level']:03d}"
                if row['fuel_used_kg'] != '':
                    text += (f", fuel used {row['fuel_used_kg']} kg"
                             + (f", remaining {row['fuel_remaining_kg']} kg"
                                if row['fuel_remaining_kg'] != '' else ''))
            point.description = _text(text)
    (olat, olon), (dlat, dlon) = doc['lower']['path'][0], doc['lower']['path'][-1]
    levels = endpoint_levels(doc)
    for role, lat, lon in (('Origin', olat, olon), ('Destination', dlat, dlon)):
        end = kml.newpoint(name=_text(role), coords=[(_lon180(lon), float(lat))])
        end_levels = levels.get(role.lower())
        if end_levels:
            verb = 'leaves at' if role == 'Origin' else 'arrives at'
            end.description = _text('; '.join(f'{_LABEL[n]} {verb} FL{fl:03d}'
                                              for n, fl in end_levels['flight_level'].items()))
    return kml


def write_kml(doc: dict, path: str | PathLike[str], plans: dict[str, FlightPlan] | None = None,
              departure: datetime | None = None) -> Path:
    """Write :func:`to_kml` to ``path`` (UTF-8); return the path."""
    path = Path(path)
    path.write_text(to_kml(doc, plans, departure).kml(), encoding='utf-8')
    return path
