"""KML 2.2 for Google Earth, written with simplekml: paths, filed points, the interval band.

The document holds, in folders:

- ``Paths``: the lower, upper, mean-wind and no-wind paths as LineStrings (every node of the
  plan, coordinates ``lon,lat``), each with its flight time in the description;
- ``Trajectory interval band``: the polygon between the lower and the upper path (the lower
  path forward, the upper one back), semi-transparent;
- one folder per filed route (``Filed route: lower`` ...): its Item 15 and each significant
  point as a Placemark with its EET and ETO in the description;
- ``Origin`` and ``Destination`` Points.

Longitudes are written in -180..180, as KML requires.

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

from interval_planner.outputs.flightplan import FlightPlan, waypoint_rows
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
    return (float(lon_deg) + 180.0) % 360.0 - 180.0


def _coords(path) -> list[tuple[float, float]]:
    return [(_lon180(lon), float(lat)) for lat, lon in path]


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
    for name, (colour, width) in _STYLE.items():
        p = doc[name]
        line = paths.newlinestring(name=_text(name), coords=_coords(p['path']))
        line.description = _text(f"{_LABEL[name]}: {p['time_s']:.0f} s "
                                 f"({hours_minutes(p['time_s'])}), "
                                 f"{p['distance_m'] / 1000:.0f} km")
        line.tessellate = 1
        line.style.linestyle.color = simplekml.Color.hex(colour)
        line.style.linestyle.width = width
    band = kml.newfolder(name=_text('Trajectory interval band'))
    ring = _coords(doc['lower']['path']) + _coords(doc['upper']['path'])[::-1]
    polygon = band.newpolygon(name=_text('band between the lower and upper paths'),
                              outerboundaryis=ring + ring[:1])
    polygon.tessellate = 1
    polygon.style.polystyle.color = _BAND_COLOUR
    polygon.style.linestyle.color = simplekml.Color.changealphaint(
        160, simplekml.Color.hex('c0392b'))
    for name, plan in (plans or {}).items():
        folder = kml.newfolder(name=_text(f'Filed route: {name}'))
        folder.description = _text(plan.item15)
        for row in waypoint_rows(plan, departure):
            point = folder.newpoint(name=_text(row['point']),
                                    coords=[(_lon180(row['lon_deg']), row['lat_deg'])])
            text = f"EET {row['eet']}"
            if row['eto_utc']:
                text += f"; ETO {row['eto_utc']}"
            if row['leg_nm'] != '':
                text += (f"; leg {row['leg_nm']} NM, {row['leg_time']}, tailwind "
                         f"{row['tailwind_kt']} kt, crosswind {row['crosswind_kt']} kt")
            point.description = _text(text)
    (olat, olon), (dlat, dlon) = doc['lower']['path'][0], doc['lower']['path'][-1]
    for role, lat, lon in (('Origin', olat, olon), ('Destination', dlat, dlon)):
        kml.newpoint(name=_text(role), coords=[(_lon180(lon), float(lat))])
    return kml


def write_kml(doc: dict, path: str | PathLike[str], plans: dict[str, FlightPlan] | None = None,
              departure: datetime | None = None) -> Path:
    """Write :func:`to_kml` to ``path`` (UTF-8); return the path."""
    path = Path(path)
    path.write_text(to_kml(doc, plans, departure).kml(), encoding='utf-8')
    return path
