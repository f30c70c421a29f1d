"""The values of a GRIB field: which decoder unpacks a message, and the decoders other than
ecCodes (for :class:`wind_ingest.backends.grib_messages._Decoder`, in the reader child).

Headers are always read by ecCodes. The values go, message by message, to (mode ``auto``,
the default):

* **the crop decoder** (:func:`_simple_crop`) for simple packing (``grid_simple``, GRIB1 or
  GRIB2) without a bitmap, when the field is cropped: it reads from the file only the bytes of
  the crop's rows and unpacks only the crop's nodes, with ecCodes' own formula
  (``(X * 2**E + R) * 10**-D`` in float64, the scale factors raised as ecCodes raises them);
  ecCodes would unpack the whole field (a 0.25 deg global field is 1.04 M values, the North
  Atlantic 0.08 M of them);
* **gribberish** (PyPI, Rust) for the packings of :data:`GRIBBERISH_PACKINGS`, those it
  decodes faster than ecCodes with equal values (``bench/bench_decode.py``); one-field GRIB2
  messages only (it reads the first field of a message, so the NCEP u+v message is
  ecCodes');
* **ecCodes** (``codes_get_values``) for everything else, and for any message that either of
  the others cannot decode (a failure falls back; ecCodes then names the problem as ever).

``WIND_INGEST_GRIB_DECODER`` (:data:`DECODER_ENV`) chooses otherwise: ``eccodes`` decodes
every value with ecCodes (the reader before this module, to compare with), ``gribberish``
sends every one-field message (GRIB1 or GRIB2) to gribberish (ecCodes where it fails),
``auto`` is the default. The reader helper process inherits the environment when it
starts: set it before the first read.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import Any

import numpy as np

from wind_ingest.errors import ForecastFileError

__all__ = ['DECODER_ENV', 'DECODERS', 'GRIBBERISH_PACKINGS', 'decoder_mode', 'field_values',
           'packing_half_step']

#: The environment variable that chooses the decoder of GRIB values.
DECODER_ENV = 'WIND_INGEST_GRIB_DECODER'
#: Its values: the default first.
DECODERS = ('auto', 'eccodes', 'gribberish')
#: Packings that gribberish decodes faster than ecCodes, values equal to ecCodes' within the
#: packing precision (bench/bench_decode.py, a 0.25 deg global field: grid_png 15 ms against
#: ecCodes' 20 ms). It is slower on grid_simple (x4.4), grid_ccsds (x1.6),
#: grid_complex_spatial_differencing (x2.4) and level with ecCodes on grid_jpeg; it panics
#: on grid_complex and cannot read grid_ieee.
GRIBBERISH_PACKINGS = frozenset({'grid_png'})
#: Bits per value the crop decoder unpacks (ecCodes packs 1..32 in grid_simple; 0, a
#: constant field, is left to ecCodes).
_CROP_BITS = range(1, 33)
#: Most bytes of one field the crop decoder reads (a corrupt length goes to ecCodes).
_MAX_FIELD_BYTES = 1 << 31


def decoder_mode() -> str:
    """The decoder mode :data:`DECODER_ENV` names (``auto`` where unset).

    Raises
    ------
    ForecastFileError
        For a value that is not one of :data:`DECODERS`.
    """
    value = os.environ.get(DECODER_ENV, '').strip().lower() or DECODERS[0]
    if value not in DECODERS:
        raise ForecastFileError(
            f'{DECODER_ENV}={os.environ.get(DECODER_ENV)!r}: expected one of '
            f'{", ".join(DECODERS)}')
    return value


def packing_half_step(binary_scale: int, decimal_scale: int) -> float:
    """Half the step of a packed value, ``0.5 * 2**E * 10**-D`` (GRIB simple packing and its
    relatives: ``Y = (R + X * 2**E) * 10**-D``): two decoders agree within this."""
    return 0.5 * 2.0 ** binary_scale * 10.0 ** -decimal_scale


def _codes_power(exponent: int, base: int) -> float:
    """``base ** exponent`` as ecCodes computes it (``codes_power``: repeated division or
    multiplication in double), so that the crop decoder rounds as ecCodes does."""
    value = 1.0
    if exponent == 0:
        return value
    if exponent == 1:
        return float(base)
    while exponent < 0:
        value /= base
        exponent += 1
    while exponent > 0:
        value *= base
        exponent -= 1
    return value


def _unpack(band: bytes, first_bit: np.ndarray, bits: int) -> np.ndarray:
    """The unsigned integers of ``bits`` bits (1..32) that start at the bit offsets
    ``first_bit`` of ``band`` (big-endian bit order, as GRIB packs them)."""
    padded = band + bytes(8)
    # every 8 bytes from each byte on, as one big-endian word (a strided view, no copy)
    words = np.ndarray((len(band),), '>u8', padded, 0, (1,))
    word = words[first_bit // 8].astype(np.uint64)
    return (word << (first_bit % 8).astype(np.uint64)) >> np.uint64(64 - bits)


def _simple_crop(eccodes, h, fd: int, nj: int, ni: int, flip: bool, crop) -> np.ndarray | None:
    """The crop of a simple-packed field without a bitmap, decoded from its bytes alone;
    None where this decoder does not apply (ecCodes then decodes the field)."""
    get = eccodes.codes_get_long  # (typed: codes_get asks each key's type first)
    if get(h, 'bitmapPresent') or get(h, 'jPointsAreConsecutive') \
            or get(h, 'iScansNegatively'):
        return None
    bits = get(h, 'bitsPerValue')
    if bits not in _CROP_BITS:
        return None
    for key, neutral in (('unitsFactor', 1), ('unitsBias', 0)):  # GRIB1 local scalings
        if eccodes.codes_is_defined(h, key) and eccodes.codes_get_double(h, key) != neutral:
            return None
    start, stop = get(h, 'offsetBeforeData'), get(h, 'offsetAfterData')
    if not 0 < start < stop or stop - start > _MAX_FIELD_BYTES \
            or (stop - start) * 8 < ni * nj * bits:
        return None
    rows, runs, _lat, lon = crop
    lo = nj - rows.stop if flip else rows.start  # the band of file rows that holds the crop
    hi = nj - 1 - rows.start if flip else rows.stop - 1
    bit0 = lo * ni * bits
    first_byte, last_byte = bit0 // 8, ((hi + 1) * ni * bits + 7) // 8
    band = os.pread(fd, last_byte - first_byte,
                    int(eccodes.codes_get_message_offset(h)) + start + first_byte)
    if len(band) != last_byte - first_byte:
        return None
    out = np.empty((hi - lo + 1, lon.size))
    if bits in (8, 16, 32) and bit0 % 8 == 0:  # whole bytes: a view of the band, rows by ni
        words = np.frombuffer(band, f'>u{bits // 8}', count=(hi - lo + 1) * ni)
        packed = words.reshape(hi - lo + 1, ni)
        packed = packed[::-1] if flip else packed
        for at, span in runs:
            out[:, at:at + span.stop - span.start] = packed[:, span]
    else:
        cols = np.empty(lon.size, np.int64)
        for at, span in runs:
            cols[at:at + span.stop - span.start] = np.arange(span.start, span.stop)
        band_rows = np.arange(hi - lo, -1, -1) if flip else np.arange(hi - lo + 1)
        node = band_rows[:, None] * ni + cols[None, :]  # nodes from the band's first
        out[:] = _unpack(band, (bit0 % 8) + node * bits, bits)
    # ecCodes' formula and order: ((X * 2**E) + R) * 10**-D, in double
    out *= _codes_power(get(h, 'binaryScaleFactor'), 2)
    out += eccodes.codes_get_double(h, 'referenceValue')
    out *= _codes_power(-get(h, 'decimalScaleFactor'), 10)
    return out


def _gribberish(fd: int, offset: int, size: int, n_values: int) -> np.ndarray | None:
    """Every value of the one-field message at ``offset`` decoded by gribberish (missing
    values NaN); None where it cannot (not installed, an error or a panic of the library)."""
    try:
        import gribberish
    except ImportError:
        return None
    message = os.pread(fd, size, offset)
    if len(message) != size:
        return None
    try:
        values = gribberish.parse_grib_array(message, 0)
    except (KeyboardInterrupt, SystemExit):
        raise
    except BaseException:  # noqa: BLE001 - a Rust panic is a BaseException (pyo3)
        return None
    values = np.asarray(values, dtype=np.float64)
    return values if values.shape == (n_values,) else None


def _shaped(eccodes, h, data: np.ndarray, nj: int, ni: int, flip: bool, crop) -> np.ndarray:
    """A field's values (one per node, in the file's order) as rows of latitudes in the
    file's order (increasing where cropped), cropped: the rows a view, the columns one copy."""
    get = eccodes.codes_get
    if get(h, 'jPointsAreConsecutive'):
        data = data.reshape(ni, nj).T
    else:
        data = data.reshape(nj, ni)
    if get(h, 'iScansNegatively'):
        data = data[:, ::-1]
    if crop is not None:
        rows, runs, _lat, lon = crop
        data = (data[::-1] if flip else data)[rows]
        out = np.empty((data.shape[0], lon.size))
        for at, cols in runs:
            out[:, at:at + cols.stop - cols.start] = data[:, cols]
        data = out
    return data


def field_values(eccodes: Any, h: Any, fd: int | None, nj: int, ni: int, flip: bool,
                 crop: tuple | None,
                 mode: str = 'auto', label: str = 'GRIB message',
                 one_field: Callable[[int, int], bool] | None = None
                 ) -> tuple[np.ndarray, str]:
    """The values of the field of handle ``h`` on its regular grid of ``nj`` x ``ni`` nodes,
    and the decoder that unpacked them (``'crop'``, ``'gribberish'`` or ``'eccodes'``).

    Parameters
    ----------
    eccodes : module
        ecCodes, whose handle ``h`` (headers) is open on the file ``fd``.
    fd : int or None
        The file's descriptor, to read the message's bytes; None: ecCodes only.
    nj, ni : int
        Rows and columns of the grid; the caller has checked that the message holds
        ``nj * ni`` values.
    flip : bool
        Latitudes decrease in the file.
    crop : tuple or None
        ``(rows, runs, lat, lon)`` of the crop (:meth:`_Decoder.grid`), or None.
    mode : str
        One of :data:`DECODERS`.
    label : str
        Names the message in errors (``FILE: GRIB message 3``).
    one_field : callable, optional
        ``one_field(offset, size)``: whether the GRIB2 message of ``size`` bytes at byte
        ``offset`` of the file holds one field (the crop decoder and gribberish read only
        the first); None: no GRIB2 message goes to either.

    Returns
    -------
    (ndarray [shape=(rows, cols)], str)
        float64, missing values NaN; rows as :meth:`_Decoder.fields` gives them (cropped:
        latitudes increasing), and the decoder's name.

    Raises
    ------
    ForecastFileError
        ecCodes decoded another number of values than the grid has nodes.
    """
    get = eccodes.codes_get
    if fd is not None and mode != 'eccodes':
        packing = get(h, 'packingType')
        offset = int(eccodes.codes_get_message_offset(h))
        size = int(eccodes.codes_get_message_size(h))
        # Both fast decoders read the message's bytes from its first data section: only a
        # message of one field is theirs (in a GRIB2 message of several, as NCEP's u+v,
        # every field reports the same offsets; ecCodes decodes the field itself).
        alone = get(h, 'edition') == 1 or (one_field is not None and one_field(offset, size))
        if mode == 'auto' and crop is not None and packing == 'grid_simple' and alone:
            data = _simple_crop(eccodes, h, fd, nj, ni, flip, crop)
            if data is not None:
                return data, 'crop'
        if mode == 'gribberish' or packing in GRIBBERISH_PACKINGS:
            if alone:
                values = _gribberish(fd, offset, size, nj * ni)
                if values is not None:
                    return _shaped(eccodes, h, values, nj, ni, flip, crop), 'gribberish'
    data = eccodes.codes_get_values(h)
    if data.size != ni * nj:
        raise ForecastFileError(f'{label} has {data.size} values for a grid of {nj} x {ni} '
                                'nodes')
    data = _shaped(eccodes, h, data, nj, ni, flip, crop)
    if get(h, 'bitmapPresent'):
        data = np.where(data == get(h, 'missingValue'), np.nan, data)
    return data, 'eccodes'
