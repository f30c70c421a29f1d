"""The one summary of a plan, from its TrajectoryInterval document.

The command line, the demo and the report's Markdown all describe a result with these
lines, so a fact is formatted in one place.

Text from documents is data. A request id, a forecast id, a source, a setting: any string
that came in a document or a file is put into an output only through one of the helpers
here, so that it cannot change the output's structure: :func:`printable` (plain text: every
control character written as its escape, ``\\n``), :func:`markdown_text` (Markdown: that, and
a backslash before every character Markdown or a GFM table would read), :func:`figure_text`
(matplotlib: that, and ``$`` escaped, so no mathtext). Ordinary ids (``AA123``,
``synthetic-jet-2016-34``) come out as they went in.
"""

from __future__ import annotations

__all__ = ['M_PER_NM', 'doc_value', 'figure_text', 'flight_line', 'fuel_parts',
           'fuel_parts_text', 'hours_minutes', 'markdown_text', 'members_line',
           'position_value', 'printable', 'settings_line', 'summary', 'times_line']

import re
import unicodedata
from collections.abc import Callable
from numbers import Real

from wind_ingest.units import M_PER_NM

#: Characters that are not text: line and paragraph separators, surrogates (no UTF-8) and
#: the bidirectional controls that reorder what is shown (besides every Cc control).
_NOT_TEXT_CATEGORIES = frozenset({'Cc', 'Cs', 'Zl', 'Zp'})
_BIDI = frozenset('\u061c\u200e\u200f\u202a\u202b\u202c\u202d\u202e\u2066\u2067\u2068\u2069')
_NAMED = {'\n': '\\n', '\r': '\\r', '\t': '\\t'}
#: What Markdown (CommonMark and GFM: emphasis, code, links, images, HTML, entities,
#: headings, tables, strikethrough, math) could read as structure; each gets a backslash.
_MARKDOWN = frozenset('\\`*_{}[]()#!|<>&$~')
#: A URL scheme's colon (``javascript:``, ``https:``) and ``www.``: escaped, so no
#: (auto)link is formed.
_LINK = re.compile(r'(?i)\b(javascript|vbscript|data|file|https?|ftp|mailto|www)([:.])')


def _escape(char: str) -> str:
    if char in _NAMED:
        return _NAMED[char]
    code = ord(char)
    return f'\\x{code:02x}' if code < 0x100 else (
        f'\\u{code:04x}' if code < 0x10000 else f'\\U{code:08x}')


def _not_text(char: str) -> bool:
    return (unicodedata.category(char) in _NOT_TEXT_CATEGORIES or char in _BIDI
            or char in '\ufffe\uffff')


def printable(value: object) -> str:
    """``str(value)`` on one line: each control character (newline, tab, ESC, NUL, line
    separators, lone surrogates, bidirectional overrides) written as its escape (``\\n``,
    ``\\x1b``, ``\\u202e``); everything else as it is."""
    text = str(value)
    if text.isprintable():
        return text
    return ''.join(_escape(c) if _not_text(c) else c for c in text)


def markdown_text(value: object) -> str:
    """``value`` as Markdown text that renders as itself and nothing more.

    :func:`printable` (no newline, so nothing starts a line: no heading, list or table row),
    then a backslash before each of ``\\ ` * _ { } [ ] ( ) # ! | < > & $ ~`` (no code span,
    emphasis, link, image, HTML, entity, table cell or math; an ``_`` between letters or
    digits, which cannot, is left alone), and before the ``:`` of a URL scheme and the ``.``
    of ``www.`` (no autolink). ``AA123``, ``synthetic-jet-2016-34``, ``flight_1`` and ISO
    times are unchanged.
    """
    text = printable(value)
    out = []
    for i, c in enumerate(text):
        # an underscore between letters or digits opens no emphasis (flight_1 stays so)
        inside_word = (c == '_' and 0 < i < len(text) - 1 and text[i - 1].isalnum()
                       and text[i + 1].isalnum())
        out.append('\\' + c if c in _MARKDOWN and not inside_word else c)
    return _LINK.sub(r'\1\\\2', ''.join(out))


def figure_text(value: object) -> str:
    """``value`` for a matplotlib text: :func:`printable`, and ``$`` escaped as ``\\$`` (shown
    as ``$``; an even number of them would otherwise start mathtext)."""
    return printable(value).replace('$', r'\$')


def doc_value(value: object, text: Callable[[object], str] = printable) -> str:
    """A document's value in an output: a number, or a list or tuple of numbers, as Python
    writes it (``[30.0, -90.0]``); anything else through ``text``."""
    if isinstance(value, Real) and not isinstance(value, bool):
        return str(value)
    if (isinstance(value, list | tuple)
            and all(isinstance(v, Real) and not isinstance(v, bool) for v in value)):
        return str(value)
    return text(value)


def position_value(value: object, text: Callable[[object], str] = printable) -> str:
    """A document's ``[lat, lon]`` position as :func:`doc_value` writes it, the longitude in
    -180..180 (the planner's frame runs on past 180 across the antimeridian: ``[47.45,
    237.75]`` is written ``[47.45, -122.25]``); anything but two numbers as :func:`doc_value`.
    """
    if (isinstance(value, list | tuple) and len(value) == 2
            and all(isinstance(v, Real) and not isinstance(v, bool) for v in value)):
        lat, lon = value
        if -180.0 <= lon <= 180.0:
            return doc_value(value, text)
        return str([lat, round((float(lon) + 180.0) % 360.0 - 180.0, 9)])
    return doc_value(value, text)


def hours_minutes(time_s: float) -> str:
    """``12345`` -> ``'3:26'`` (h:mm, rounded to the minute)."""
    minutes = round(time_s / 60.0)
    return f'{minutes // 60}:{minutes % 60:02d}'


def settings_line(doc: dict, text: Callable[[object], str] = printable) -> str:
    """Route (an end given as an airport code with its code), speed, grid and interval
    method; the document's strings through ``text`` (:func:`printable`, or
    :func:`markdown_text` for Markdown)."""
    s = doc['settings']
    c = s.get('grey_c')
    model = s.get('ground_speed', 'paper')  # results recorded before the triangle model
    shape = s['grid_shape']

    def v(value: object) -> str:
        return doc_value(value, text)

    def end(name: str) -> str:  # an end given as an airport code: the code first
        code = s.get(f'{name}_code')
        return (f'{v(code)} ' if code else '') + position_value(s[f'{name}_deg'], text)

    speed = (f"Mach {s['mach']:g} (a TAS per level)" if s.get('plan_3d')
             and isinstance(s.get('mach'), Real) else
             f"TAS {s['tas_kt']:.0f} kt ({s['tas_mps']:.1f} m/s)")
    return (f"forecast {v(doc['forecast_id'])}: route {end('origin')} -> "
            f"{end('destination')} ({v(s['direction'])}), {speed}, grid {v(shape[0])} x "
            f"{v(shape[1])} "
            f"({s['dlat_deg']:g} x {s['dlon_deg']:g} deg), K={v(s['fanout'])}, {v(model)} "
            f"ground speed, {v(s['quantifier'])} intervals"
            + (f' (c={c:g})' if c is not None else '')
            + (f"; in time (4-D) from {v(s['departure_time'])} on {len(s['valid_times'])} steps"
               if s.get('departure_time') else ''))


def times_line(doc: dict) -> str:
    """The trajectory interval with the mean-wind and no-wind times."""
    return (f"trajectory interval: T_lo = {doc['lower']['time_s']:.0f} s, "
            f"T_hi = {doc['upper']['time_s']:.0f} s; mean wind {doc['mean']['time_s']:.0f} s, "
            f"no wind {doc['no_wind']['time_s']:.0f} s "
            f"({doc['no_wind']['distance_m'] / 1000:.0f} km)")


#: Slack [kg] of the fuel or cost bracket: the documents' fuel is to 0.1 kg.
COST_SLACK_KG = 0.05


def _cost_coverage(doc: dict) -> str | None:
    """A 3-D fuel or cost plan's member coverage against the objective's bracket: each
    path's cost (trip fuel, or fuel + cost index x minutes) between those of the lower and
    upper paths; None for a time objective or paths without fuel."""
    s = doc.get('settings') or {}
    objective = s.get('objective')
    paths = [doc['lower'], doc['upper'], *doc['members']]
    if not s.get('plan_3d') or objective not in ('fuel', 'cost') \
            or not all('fuel_kg' in p for p in paths):
        return None
    ci = float(s.get('cost_index_kg_per_min') or 0.0) if objective == 'cost' else 0.0

    def cost(p: dict) -> float:
        return float(p['fuel_kg'][-1]) + ci * float(p['time_s']) / 60.0

    lo, hi = sorted((cost(doc['lower']), cost(doc['upper'])))
    inside = sum(lo - COST_SLACK_KG <= cost(m) <= hi + COST_SLACK_KG for m in doc['members'])
    what = 'trip fuel' if objective == 'fuel' else f'fuel + {ci:g} kg/min x time'
    return (f"{inside} of {len(doc['members'])} inside the {objective} bracket "
            f"[{lo:.0f}, {hi:.0f}] kg ({what}, of the lower and upper paths)")


def members_line(doc: dict) -> str | None:
    """Member times and coverage, or None for a plan without members: against
    [T_lo, T_hi], or for a 3-D fuel or cost plan against the objective's bracket (the
    interval bounds the objective, not the time)."""
    if 'coverage' not in doc:
        return None
    times = sorted(m['time_s'] for m in doc['members'])
    c = doc['coverage']
    against = _cost_coverage(doc)
    if against is None:
        against = (f"{doc_value(c['members_inside'])} of {doc_value(c['members'])} inside "
                   '[T_lo, T_hi]')
    return f"members: {times[0]:.0f} .. {times[-1]:.0f} s; coverage {against}"


def flight_line(doc: dict) -> str | None:
    """A 3-D plan's aircraft, objective, levels and fuel (the block fuel: the largest trip
    fuel of the four paths), or None for a 2-D plan."""
    if 'flight_level' not in (doc.get('lower') or {}):
        return None
    s = doc['settings']
    levels = [fl for name in ('lower', 'upper', 'mean', 'no_wind')
              for fl in doc[name]['flight_level']]
    speed = (f"Mach {s['mach']:g}" if isinstance(s.get('mach'), Real)
             else f"TAS {s['tas_kt']:.0f} kt")
    text = (f"3-D: aircraft {printable(s.get('aircraft') or 'none')}, {speed}, objective "
            f"{printable(s.get('objective', 'time'))}; levels FL{min(levels):03d} .. "
            f"FL{max(levels):03d}")
    fuel = {name: doc[name]['fuel_kg'][-1] for name in ('lower', 'upper', 'mean', 'no_wind')
            if 'fuel_kg' in doc[name]}
    block = s.get('block_fuel_kg')
    if isinstance(block, Real):
        text += f'; block fuel {block:.0f} kg{fuel_parts_text(s)} (trip fuel: ' + ', '.join(
            f'{name} {kg:.0f}' for name, kg in fuel.items()) + ' kg)'
    return text


def fuel_parts(settings: dict) -> dict | None:
    """A result's ``fuel_breakdown`` (:mod:`interval_planner.aircraft.reserves`) when all its
    numbers are numbers, else None (an older document: its block fuel is its trip fuel)."""
    parts = settings.get('fuel_breakdown')
    keys = ('trip_kg', 'contingency_kg', 'final_reserve_kg', 'holding_fuel_flow_kgps',
            'holding_ias_mps', 'landing_mass_kg', 'zero_fuel_mass_kg')
    if not isinstance(parts, dict) or not all(
            isinstance(parts.get(k), Real) and not isinstance(parts.get(k), bool)
            for k in keys):
        return None
    return parts


def fuel_parts_text(settings: dict) -> str:
    """`` = trip T + contingency C + final reserve R, no taxi, alternate or extra fuel;
    zero-fuel mass Z kg`` of a result's fuel breakdown (empty without one)."""
    parts = fuel_parts(settings)
    if parts is None:
        return ''
    return (f" = trip {parts['trip_kg']:.0f} + contingency {parts['contingency_kg']:.0f} + "
            f"final reserve {parts['final_reserve_kg']:.0f}, no taxi, alternate or extra "
            f"fuel; zero-fuel mass {parts['zero_fuel_mass_kg']:.0f} kg")


def summary(doc: dict) -> str:
    """A plain-text summary of a TrajectoryInterval document (ok or error); the document's
    strings :func:`printable` (a request id cannot add a line or a terminal escape)."""
    if doc.get('status') != 'ok':
        return (f"request {printable(doc.get('request_id'))}: plan failed: "
                f"{printable(doc.get('error'))}")
    lines = [settings_line(doc), times_line(doc), flight_line(doc), members_line(doc),
             *warning_lines(doc)]
    return '\n'.join(line for line in lines if line is not None)


def warning_lines(doc: dict) -> list[str]:
    """The 3-D planner's warnings (a path whose drag exceeds OpenAP's maximum cruise
    thrust), one line each: they are in ``settings.flight.warnings``, which a reader of the
    summary would not open."""
    flight = (doc.get('settings') or {}).get('flight')
    warnings = flight.get('warnings') if isinstance(flight, dict) else None
    return [f'warning: {printable(w)}' for w in warnings or () if isinstance(w, str)]
