"""The one summary of a plan, from its TrajectoryInterval document.

The command line, the demo and the report's Markdown all describe a result with these
lines, so a fact is formatted in one place.
"""

from __future__ import annotations

__all__ = ['M_PER_NM', 'hours_minutes', 'members_line', 'settings_line', 'summary',
           'times_line']

from wind_ingest.units import M_PER_NM


def hours_minutes(time_s: float) -> str:
    """``12345`` -> ``'3:26'`` (h:mm, rounded to the minute)."""
    minutes = round(time_s / 60.0)
    return f'{minutes // 60}:{minutes % 60:02d}'


def settings_line(doc: dict) -> str:
    """Route, speed, grid and interval method."""
    s = doc['settings']
    c = s.get('grey_c')
    model = s.get('ground_speed', 'paper')  # results recorded before the triangle model
    return (f"forecast {doc['forecast_id']}: route {s['origin_deg']} -> {s['destination_deg']} "
            f"({s['direction']}), TAS {s['tas_kt']:.0f} kt ({s['tas_mps']:.1f} m/s), grid "
            f"{s['grid_shape'][0]} x {s['grid_shape'][1]} ({s['dlat_deg']:g} x "
            f"{s['dlon_deg']:g} deg), K={s['fanout']}, {model} ground speed, "
            f"{s['quantifier']} intervals" + (f' (c={c:g})' if c is not None else '')
            + (f"; in time (4-D) from {s['departure_time']} on {len(s['valid_times'])} steps"
               if s.get('departure_time') else ''))


def times_line(doc: dict) -> str:
    """The trajectory interval with the mean-wind and no-wind times."""
    return (f"trajectory interval: T_lo = {doc['lower']['time_s']:.0f} s, "
            f"T_hi = {doc['upper']['time_s']:.0f} s; mean wind {doc['mean']['time_s']:.0f} s, "
            f"no wind {doc['no_wind']['time_s']:.0f} s "
            f"({doc['no_wind']['distance_m'] / 1000:.0f} km)")


def members_line(doc: dict) -> str | None:
    """Member times and coverage, or None for a plan without members."""
    if 'coverage' not in doc:
        return None
    times = sorted(m['time_s'] for m in doc['members'])
    c = doc['coverage']
    return (f"members: {times[0]:.0f} .. {times[-1]:.0f} s; coverage {c['members_inside']} "
            f"of {c['members']} inside [T_lo, T_hi]")


def summary(doc: dict) -> str:
    """A plain-text summary of a TrajectoryInterval document (ok or error)."""
    if doc.get('status') != 'ok':
        return f"request {doc.get('request_id')}: plan failed: {doc.get('error')}"
    lines = [settings_line(doc), times_line(doc), members_line(doc)]
    return '\n'.join(line for line in lines if line is not None)
