"""GRIB messages read from their bytes: keys found by their octets, one decoder per message
layout, and a file split into parts that child processes decode at once (for
:mod:`wind_ingest.backends.grib`)."""

from __future__ import annotations

import os
from datetime import UTC, datetime

import numpy as np

from wind_ingest.backends.grib_values import decoder_mode, field_values
from wind_ingest.backends.isolate import (
    open_regular,
)
from wind_ingest.errors import EnsembleError, ForecastFileError
from wind_ingest.grids import crop_indices

#: Most nodes on one axis of a GRIB grid (0.01 deg global is 36000 columns).
_MAX_AXIS_NODES = 100_000
#: Most nodes of one GRIB grid (0.05 deg global is 26 M).
_MAX_GRID_NODES = 50_000_000


def _time(path, index, date, time):
    try:
        return datetime.strptime(f'{date:08d}{time:04d}', '%Y%m%d%H%M').replace(tzinfo=UTC)
    except (ValueError, TypeError):
        raise ForecastFileError(
            f'{path}: GRIB message {index} has an invalid date or time') from None


#: The concept keys (slow: ecCodes matches each against its parameter tables, 5-10 ms per
#: key and message) that :class:`_Decoder` looks up once per header of a kind.
_CONCEPTS = ('shortName', 'name', 'units')
#: Octets [from, to) of a GRIB2 section (numbered from 1, as the WMO manual does) that hold
#: times and ensemble numbers, no parameter: cleared in :func:`_parameter_key`. Section 1:
#: the reference time (year..second). Section 4, product definition templates 4.0 and 4.1:
#: forecastTime, and for 4.1 typeOfEnsembleForecast, perturbationNumber,
#: numberOfForecastsInEnsemble. No condition of ecCodes' paramId/shortName/name/units
#: concept tables (GRIB2, every centre) tests a key read from these octets.
_TIME_OCTETS = {1: ((13, 20),), (4, 0): ((19, 23),), (4, 1): ((19, 23), (35, 38))}
#: The most bytes read to find sections 0-4 of a message.
_HEADER_READ_BYTES = 1 << 16


def _runs(cols: np.ndarray) -> list[tuple[int, slice]]:
    """``cols`` (column indices) as (position, slice) runs of consecutive columns: one, or
    two where a crop wraps round a global grid."""
    breaks = np.flatnonzero(np.diff(cols) != 1) + 1
    starts = [0, *breaks.tolist()]
    stops = [*breaks.tolist(), cols.size]
    return [(a, slice(int(cols[a]), int(cols[b - 1]) + 1)) for a, b in zip(starts, stops,
                                                                          strict=True)]


def _parameter_key(fd: int, offset: int) -> bytes | None:
    """What identifies the parameter of the one-field GRIB2 message at byte ``offset`` of the
    file ``fd``: sections 0 to 4 less the total length, reference time, forecast time and
    ensemble number (``_TIME_OCTETS``); messages with the same key have the same
    ``_CONCEPTS``. None for another edition, several fields in one message, another layout,
    or bytes that do not parse: the concepts are then looked up for that message alone."""
    head = os.pread(fd, _HEADER_READ_BYTES, offset)
    if len(head) < 16 or head[:4] != b'GRIB' or head[7] != 2:
        return None
    total = int.from_bytes(head[8:16], 'big')
    parts, pos, number = [head[4:8]], 16, 0
    while number < 4:
        if pos + 5 > len(head):
            return None
        size, number = int.from_bytes(head[pos:pos + 4], 'big'), head[pos + 4]
        if size < 5 or pos + size > len(head) or number not in (1, 2, 3, 4):
            return None
        section = bytearray(head[pos:pos + size])
        template = int.from_bytes(section[7:9], 'big') if number == 4 else None
        for start, stop in _TIME_OCTETS.get(1 if number == 1 else (number, template), ()):
            if stop - 1 > size:
                return None
            section[start - 1:stop - 1] = bytes(stop - start)
        parts.append(bytes(section))
        pos += size
    # Then exactly one field: sections 5, (6,) 7 and the end marker '7777'.
    for expected in (5, 6, 7):
        tail = os.pread(fd, 5, offset + pos)
        if len(tail) < 5 or tail[4] != expected:
            if expected == 6:
                continue
            return None
        pos += int.from_bytes(tail[:4], 'big')
    if pos + 4 != total or os.pread(fd, 4, offset + pos) != b'7777':
        return None
    return b''.join(parts)


class _Decoder:
    """The keys and values of each field of one file, in the reader child.

    The slow keys (``_CONCEPTS``) are looked up once per parameter (:func:`_parameter_key`),
    axes and crop indices once per grid; values are decoded into float64 and cropped at
    once by :func:`wind_ingest.backends.grib_values.field_values` (simple packing: only the
    crop's nodes are unpacked; the decoder per ``mode``, by default the one
    ``WIND_INGEST_GRIB_DECODER`` names), so
    that no field is kept whole. ``decoded`` maps each decoded message's number to the
    decoder that unpacked it.
    """

    def __init__(self, eccodes, path, wanted, level_hpa, area=None, halo=0, mode=None):
        self.eccodes, self.path, self.wanted, self.level_hpa = eccodes, path, wanted, level_hpa
        self.area, self.halo, self.fd = area, halo, None
        #: The levels [hPa] whose values are decoded (``level_hpa``: one, a list, None: all).
        self.levels = None if level_hpa is None else set(
            level_hpa if isinstance(level_hpa, (list, tuple)) else [level_hpa])
        self.mode = decoder_mode() if mode is None else mode
        self.decoded: dict[int, str] = {}
        self.concepts: dict[bytes, tuple] = {}
        self.grids: dict[tuple, tuple] = {}

    def concept_values(self, h) -> tuple:
        get = self.eccodes.codes_get
        key = None
        if self.fd is not None:
            try:
                key = _parameter_key(self.fd, int(self.eccodes.codes_get_message_offset(h)))
            except (OSError, ValueError, self.eccodes.CodesInternalError):
                key = None
        if key is None:
            return tuple(get(h, k) for k in _CONCEPTS)
        if key not in self.concepts:
            self.concepts[key] = tuple(get(h, k) for k in _CONCEPTS)
        return self.concepts[key]

    def fields(self, h, index) -> dict:
        eccodes, path = self.eccodes, self.path
        get = eccodes.codes_get
        info = dict(zip(_CONCEPTS, self.concept_values(h), strict=True))
        info.update({'centre': get(h, 'centre'), 'typeOfLevel': get(h, 'typeOfLevel'),
                     'level': get(h, 'level'), 'dataType': get(h, 'dataType'),
                     'gridType': get(h, 'gridType'), 'edition': get(h, 'edition')})
        info['number'] = (get(h, 'number') if eccodes.codes_is_defined(h, 'number') else 0)
        info['valid'] = _time(path, index, get(h, 'validityDate'), get(h, 'validityTime'))
        info['run'] = _time(path, index, get(h, 'dataDate'), get(h, 'dataTime'))
        info['step'] = str(get(h, 'stepRange'))
        if info['gridType'] != 'regular_ll':
            return info
        grid = self.grid(h, index)
        lat, lon, flip, crop = grid
        if not (info['typeOfLevel'] == 'isobaricInhPa' and info['shortName'] in self.wanted
                and (self.levels is None or info['level'] in self.levels)):
            info['lat'], info['lon'] = lat, lon
            return info
        nj, ni = lat.size, lon.size
        size = eccodes.codes_get_size(h, 'values')
        if size != ni * nj:  # checked before decoding: a corrupt count allocates nothing
            raise ForecastFileError(
                f'{path}: GRIB message {index} has {size} values for a grid of '
                f'{nj} x {ni} nodes')
        if crop is not None:
            lat, lon = crop[2], crop[3]
        data, self.decoded[index] = field_values(
            eccodes, h, self.fd, nj, ni, flip, crop, self.mode,
            f'{path}: GRIB message {index}', self.one_field)
        info['lat'], info['lon'], info['values'] = lat, lon, data
        return info

    def one_field(self, offset: int, size: int) -> bool:
        """Whether the GRIB2 message of ``size`` bytes at byte ``offset`` of the file holds
        exactly one field."""
        if self.fd is None:
            return False
        try:
            return _grib2_message(self.fd, offset, offset + size) == (size, 1)
        except OSError:
            return False

    def grid(self, h, index) -> tuple:
        """(lat, lon, flip, crop) of a regular_ll field: the axes (in the file's order) and,
        where an area is given and fits, (rows, cols, lat, lon) of its crop."""
        get = self.eccodes.codes_get
        ni, nj = get(h, 'Ni'), get(h, 'Nj')
        if not (1 <= ni <= _MAX_AXIS_NODES and 1 <= nj <= _MAX_AXIS_NODES
                and ni * nj <= _MAX_GRID_NODES):
            raise ForecastFileError(
                f'{self.path}: GRIB message {index} has a grid of {nj} x {ni} nodes, expected '
                f'1 to {_MAX_AXIS_NODES} on each axis and at most {_MAX_GRID_NODES} in all')
        lat0 = get(h, 'latitudeOfFirstGridPointInDegrees')
        lat1 = get(h, 'latitudeOfLastGridPointInDegrees')
        lon0 = get(h, 'longitudeOfFirstGridPointInDegrees')
        lon1 = get(h, 'longitudeOfLastGridPointInDegrees')
        if get(h, 'iScansNegatively'):
            lon0, lon1 = lon1, lon0
        if lon1 < lon0:
            lon1 += 360.0
            if lon1 > 360.0:  # a grid that wraps past 360 (ECMWF's 180..179.75, a crop
                lon0, lon1 = lon0 - 360.0, lon1 - 360.0  # 340..20): from -180..180 on
        key = (ni, nj, lat0, lat1, lon0, lon1)
        if key not in self.grids:
            lat, lon = np.linspace(lat0, lat1, nj), np.linspace(lon0, lon1, ni)
            flip = lat.size > 1 and lat[0] > lat[-1]
            crop = None
            if self.area is not None:
                try:  # an area that does not fit: the field is sent whole, the parent says so
                    rows, cols, new_lat, new_lon = crop_indices(lat[::-1] if flip else lat, lon,
                                                                self.area, self.halo)
                    crop = (rows, _runs(cols), new_lat, new_lon)
                except (EnsembleError, IndexError, ValueError):
                    crop = None
            self.grids[key] = (lat, lon, flip, crop)
        return self.grids[key]


#: Files from this size on are decoded by several reader children at once, each a run of
#: whole messages [bytes]; smaller files are read by one child.
SPLIT_MIN_BYTES = 64 << 20
#: Most reader children that share one file.
MAX_READER_PARTS = 4
#: Most messages of a file that is split (their headers are walked in this process).
_SPLIT_MAX_MESSAGES = 100_000


def _reader_parts() -> int:
    """How many children read one large file: the cores this process may run on, at most
    ``MAX_READER_PARTS``."""
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        cores = os.cpu_count() or 1
    return max(1, min(MAX_READER_PARTS, cores))


def _grib2_message(fd: int, offset: int, size: int) -> tuple[int, int] | None:
    """(length, fields) of the GRIB2 message at byte ``offset`` of a file of ``size`` bytes,
    from its section lengths alone (no decoding); None unless it is one whole GRIB2 message
    whose sections run to its end marker."""
    head = os.pread(fd, 16, offset)
    if len(head) < 16 or head[:4] != b'GRIB' or head[7] != 2:
        return None
    total = int.from_bytes(head[8:16], 'big')
    if not 16 + 4 <= total <= size - offset:
        return None
    pos, fields = 16, 0
    while True:
        section = os.pread(fd, 5, offset + pos)
        if len(section) < 4:
            return None
        if section[:4] == b'7777' and pos + 4 == total:
            return (total, fields) if fields else None
        length = int.from_bytes(section[:4], 'big')
        if len(section) < 5 or length < 5 or section[4] not in range(1, 8) \
                or pos + length > total - 4:
            return None
        fields += section[4] == 7
        pos += length


def _split(path: str, parts: int) -> tuple[list[list[int]], int] | None:
    """The parts of a large GRIB2 file for ``parts`` reader children: ``[offset, fields,
    first field number]`` of runs of whole messages of about equal bytes, and the centre
    (its number) of the first message, whose tables the helper loads before it forks them.

    Only section lengths are read here (plain reads, no library), to find where messages
    begin. None, and so one child for the whole file, for a small file, one that cannot be
    opened, or one that is not a clean run of GRIB2 messages to its last byte (GRIB1, bytes
    between messages, a truncated or corrupt message): that child then reports what it
    finds, as ever.
    """
    try:
        if parts < 2 or os.stat(path).st_size < SPLIT_MIN_BYTES:
            return None
        with open_regular(path) as f:
            fd = f.fileno()
            size = os.fstat(fd).st_size
            layout: list[tuple[int, int]] = []
            offset = 0
            while offset < size:
                message = _grib2_message(fd, offset, size)
                if message is None or len(layout) >= _SPLIT_MAX_MESSAGES:
                    return None
                layout.append((offset, message[1]))
                offset += message[0]
            centre = int.from_bytes(os.pread(fd, 7, 16)[5:7], 'big')  # section 1, octets 6-7
    except (ForecastFileError, OSError):
        return None
    spans: list[list[int]] = []
    first = 1
    for offset, fields in layout:
        if not spans or (len(spans) < parts and offset >= len(spans) * size / parts):
            spans.append([offset, 0, first])
        spans[-1][1] += fields
        first += fields
    return (spans, centre) if len(spans) > 1 else None
