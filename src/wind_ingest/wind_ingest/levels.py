"""A forecast of several pressure levels: a stack, one model per level (issue 23).

A stack is a tuple of :class:`~wind_ingest.WindEnsemble` (or of its intervals,
``grey_quant.WindIntervals``), one per pressure level, ordered by pressure descending
(altitude ascending), on one grid, at the same valid times and with the same members;
:func:`check_stack` is the one place that says so. Temperature is each level's own: a level
may have it and another not (the files hold it at some levels only).

Also here, as pure functions for the readers, the node and the command line: what a level
list is (:func:`parse_levels_hpa`, :func:`check_levels_hpa`) and how ``inspect`` lists the
levels of a file (:func:`levels_lines`).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from typing import Any, TypeVar

import numpy as np

from wind_ingest.ensemble import MAX_LEVEL_PA
from wind_ingest.errors import EnsembleError, ForecastFileError
from wind_ingest.time_axis import TimeAxis
from wind_ingest.times import times_listing

__all__ = ['ALL_LEVELS', 'MAX_LEVELS', 'PA_PER_HPA', 'WIND_NAMES', 'check_levels_hpa',
           'check_stack', 'choose_levels', 'levels_lines', 'levels_refusal', 'levels_text',
           'parse_levels_hpa',
           'stack_id', 'wind_levels', 'winds_text']

PA_PER_HPA = 100.0  # hPa -> Pa
#: Most levels one stack holds: ERA5 has 37 pressure levels, GFS 0.25 deg 41.
MAX_LEVELS = 100
#: The word that asks for every pressure level a file has winds at.
ALL_LEVELS = 'all'
#: The fields a level needs to be one of the stack: u and v, or (geostrophic winds)
#: geopotential, ``z`` or ``gh``.
WIND_NAMES = {False: (('u', 'v'),), True: (('z',), ('gh',))}

M = TypeVar('M', bound=TimeAxis)


def levels_text(levels_hpa: Iterable[float]) -> str:
    """``1000, 850, 250`` [hPa], pressure descending."""
    return ', '.join(f'{v:g}' for v in sorted(levels_hpa, reverse=True))


def stack_summary(stack: Sequence[Any]) -> str:
    """``34 members on 41 x 101 nodes at 3 levels (300, 250, 200 hPa) at 2 valid times
    (...)``: what a stack of ensembles holds, as the ingest node reports it."""
    e = stack[0]
    at = '' if len(stack) == 1 else (f' at {len(stack)} levels '
                                     f'({levels_text(x.level_pa / 100 for x in stack)} hPa)')
    return (f'{e.n_members} members on {e.shape[2]} x {e.shape[3]} nodes{at} at '
            f'{e.n_steps} valid times ({times_listing(e.valid_times)})')


def check_levels_hpa(levels_hpa: object, what: str = 'levels_hpa') -> tuple[float, ...]:
    """Return ``levels_hpa`` as a tuple of pressures [hPa], descending.

    Raises
    ------
    EnsembleError
        Naming the value: not a sequence of numbers, empty, more than ``MAX_LEVELS``, a
        level outside ``0 < p <= MAX_LEVEL_PA / 100`` hPa, one given twice.
    """
    top = MAX_LEVEL_PA / PA_PER_HPA
    if isinstance(levels_hpa, (str, bytes)) or not isinstance(levels_hpa, Sequence):
        raise EnsembleError(f'{what}={levels_hpa!r}, expected a list of pressure levels in hPa')
    if not levels_hpa or len(levels_hpa) > MAX_LEVELS:
        raise EnsembleError(f'{what} holds {len(levels_hpa)} levels, expected 1 to '
                            f'{MAX_LEVELS}')
    levels = []
    for level in levels_hpa:
        if isinstance(level, bool) or not isinstance(level, (int, float, np.number)) \
                or not 0.0 < float(level) <= top:
            raise EnsembleError(f'{what}: level {level!r}, expected a pressure in '
                                f'0 < p <= {top:g} hPa')
        if float(level) in levels:
            raise EnsembleError(f'{what}: {float(level):g} hPa given twice, expected each '
                                'level once')
        levels.append(float(level))
    return tuple(sorted(levels, reverse=True))


def parse_levels_hpa(text: str) -> tuple[float, ...] | None:
    """The levels of a node parameter or an option: ``'200,250,300'`` [hPa] (descending
    on return), ``'all'`` (None: every level the files have winds at), ``''`` (an empty
    tuple: one level, as before stacks).

    Raises
    ------
    EnsembleError
        ``levels '250,x', expected pressure levels in hPa separated by commas (e.g.
        200,250,300) or all``, and what :func:`check_levels_hpa` refuses.
    """
    if not isinstance(text, str):
        raise EnsembleError(f'levels {text!r}, expected a str')
    text = text.strip()
    if not text:
        return ()
    if text.lower() == ALL_LEVELS:
        return None
    try:
        values = [float(v) for v in text.split(',')]
    except ValueError:
        raise EnsembleError(f'levels {text!r}, expected pressure levels in hPa separated by '
                            f'commas (e.g. 200,250,300) or {ALL_LEVELS}') from None
    return check_levels_hpa(values, 'levels')


def levels_refusal(text: object) -> str | None:
    """Why a ``levels`` node parameter is refused (:func:`parse_levels_hpa`), or None."""
    try:
        parse_levels_hpa(text)  # type: ignore[arg-type]
    except EnsembleError as exc:
        return str(exc)
    return None


def wind_levels(held: Mapping[float, Iterable[str]], geostrophic: bool = False) -> list[float]:
    """The levels [hPa] of a file's listing (level -> the variables there, as a backend's
    ``pressure_levels`` gives it) that have winds: u and v, or with ``geostrophic`` z or
    gh; pressure descending."""
    return sorted((level for level, names in held.items()
                   if any(set(need) <= set(names) for need in WIND_NAMES[geostrophic])),
                  reverse=True)


def winds_text(geostrophic: bool = False) -> str:
    """``u/v``, or ``z or gh``: what a level needs, as messages name it."""
    return ' or '.join('/'.join(need) for need in WIND_NAMES[geostrophic])


def choose_levels(held: Mapping[str, Sequence[float]], levels_hpa: Sequence[float] | None,
                  geostrophic: bool = False) -> list[float]:
    """The levels [hPa] to read of files that have winds at ``held`` (path -> the levels
    with winds, from :func:`wind_levels`): ``levels_hpa`` where every file holds each, or
    (None) the levels at which they all have winds, pressure descending.

    Raises
    ------
    ForecastFileError
        One line naming the file: no winds at any known pressure level, a level it does not
        hold (with the levels it has), levels that differ between files (``levels_hpa``
        None).
    """
    winds = winds_text(geostrophic)
    paths = list(held)
    for path in paths:
        if not held[path]:
            raise ForecastFileError(f'{path}: no {winds} at a known pressure level (no level '
                                    'coordinate or level variable): nothing to stack')
    if levels_hpa is None:
        for path in paths[1:]:
            if list(held[path]) != list(held[paths[0]]):
                raise ForecastFileError(
                    f'{path}: {winds} at {levels_text(held[path])} hPa, {paths[0]} at '
                    f'{levels_text(held[paths[0]])} hPa: give the levels every file holds')
        return sorted(held[paths[0]], reverse=True)
    for path in paths:
        missing = [lv for lv in levels_hpa if not any(abs(lv - h) < 1e-6 for h in held[path])]
        if missing:
            raise ForecastFileError(f'{path}: no {winds} at {levels_text(missing)} hPa; it '
                                    f'has {winds} at {levels_text(held[path])} hPa')
    return list(levels_hpa)


def levels_lines(held: Mapping[float, Iterable[str]]) -> list[str]:
    """What ``inspect`` says of a file's pressure levels: one line per level [hPa],
    pressure descending, with the variables there, after a line that says how many levels
    have winds (u and v) and temperature (t)."""
    if not held:
        return []
    with_winds = wind_levels(held)
    with_t = [level for level in with_winds if 't' in set(held[level])]
    lines = [f'  pressure levels: {len(held)} ({levels_text(held)} hPa); u/v at '
             f'{len(with_winds)}, t at {len(with_t)} of them (a stack reads the levels with '
             'u/v, t where it is)']
    width = max(len(f'{level:g}') for level in held)
    for level in sorted(held, reverse=True):
        lines.append(f'    {level:>{width}g} hPa: {", ".join(sorted(set(held[level])))}')
    return lines


def check_stack(stack: Sequence[M]) -> tuple[M, ...]:
    """Return ``stack`` as a tuple if it is one forecast of several pressure levels.

    Parameters
    ----------
    stack : sequence of WindEnsemble or WindIntervals
        One model per level, all of one kind.

    Returns
    -------
    tuple
        The models, in the order given.

    Raises
    ------
    EnsembleError, or the models' own error (``QuantError`` for intervals)
        One line naming the level and what differs: an empty stack, models of another
        kind, a level without a pressure in a stack of several, levels not ordered by
        pressure descending (or one given twice), another grid, other valid times, another
        number of members.
    """
    if isinstance(stack, TimeAxis) or not isinstance(stack, Sequence) or not stack:
        raise EnsembleError(f'stack of {type(stack).__name__}'
                            f'{"" if not isinstance(stack, Sequence) else f" of {len(stack)}"}'
                            ', expected a sequence of one forecast per pressure level (at '
                            'least one)')
    first = stack[0]
    kind = type(first)
    if not isinstance(first, TimeAxis) or any(type(m) is not kind for m in stack):
        odd = next(m for m in stack if type(m) is not kind or not isinstance(m, TimeAxis))
        raise EnsembleError(f'stack holds a {type(odd).__name__}, expected '
                            f'{kind.__name__} only, one per pressure level')
    error = kind.error
    models = tuple(stack)
    levels = [_level_of(m) for m in models]
    if len(models) > MAX_LEVELS:
        raise error(f'stack of {len(models)} levels, expected at most {MAX_LEVELS}')
    if len(models) > 1:
        if None in levels:
            k = levels.index(None)
            raise error(f'level {k} of the stack has no pressure (level_pa None), expected '
                        'one for each level of a stack of several')
        for k in range(1, len(levels)):
            if not levels[k] < levels[k - 1]:  # type: ignore[operator]
                raise error(f'levels of the stack are {_pa_listing(levels)} Pa, expected '
                            f'pressure descending (altitude ascending), each level once')
    for k, model in enumerate(models[1:], start=1):
        where = f'level {_shown(levels[k])} (stack item {k})'
        base = f'level {_shown(levels[0])}'
        if not (np.array_equal(model.lat_deg, first.lat_deg)
                and np.array_equal(model.lon_deg, first.lon_deg)):
            raise error(f'{where} is on a grid of {_grid(model)}, {base} on {_grid(first)}: '
                        'the levels of a stack share one grid')
        if model.valid_times != first.valid_times:
            raise error(f'{where} is valid at {times_listing(model.valid_times)}, {base} at '
                        f'{times_listing(first.valid_times)}: the levels share their times')
        n, n0 = _members(model), _members(first)
        if n != n0:
            raise error(f'{where} has {n} members, {base} {n0}: the levels share their '
                        'members')
    return models


def stack_id(ids: Sequence[str], levels_pa: Sequence[float | None]) -> str:
    """One forecast id for the levels of a stack, whose ids are ``ids``: theirs where they
    share it; else, where they differ only in naming their level (``f.grib2:...:250hPa``),
    that id with the span of levels (``f.grib2:...:300..200hPa``); else the first id with
    the number of levels (``a+2 levels``). At most 256 characters (the documents' limit)."""
    if len(set(ids)) == 1:
        return ids[0]
    tokens = [None if pa is None else f'{pa / PA_PER_HPA:g}hPa' for pa in levels_pa]
    if all(t is not None and t in i for t, i in zip(tokens, ids, strict=True)):
        blanks = {i.replace(t, '{}', 1) for t, i in zip(tokens, ids, strict=True)}  # type: ignore[arg-type]
        if len(blanks) == 1:
            span = f'{tokens[0].removesuffix("hPa")}..{tokens[-1]}'  # type: ignore[union-attr]
            return blanks.pop().replace('{}', span, 1)[:256]
    return f'{ids[0][:230]}+{len(ids) - 1} levels'


def _level_of(model: Any) -> float | None:
    return getattr(model, 'level_pa', None)


def _members(model: Any) -> int:
    return int(model.n_members)


def _shown(level_pa: float | None) -> str:
    return 'of unknown pressure' if level_pa is None else f'{level_pa / PA_PER_HPA:g} hPa'


def _pa_listing(levels: list[float | None]) -> str:
    return ', '.join('None' if v is None else f'{v:g}' for v in levels)


def _grid(model: Any) -> str:
    lat, lon = model.lat_deg, model.lon_deg
    return (f'{lat.size} x {lon.size} nodes (lat {lat[0]:g}..{lat[-1]:g}, lon '
            f'{lon[0]:g}..{lon[-1]:g})')
