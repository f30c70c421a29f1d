"""Encode and decode the pipeline's JSON documents, validated against their JSON Schemas.

Every document carries ``schema`` (its name) and ``version``. :func:`decode` refuses, with an
error that says what is wrong: text over the size limit, invalid JSON, NaN or Infinity, an
unknown schema or version, anything the schema does not allow, and arrays whose data does not
match their shape or holds non-finite values. Whatever it is given, the only error it raises
is :class:`MessageError`: no str or bytes, bytes that are not UTF-8, lone surrogates, nesting
deeper than the parser allows, numbers beyond float64, integers of more than
``MAX_INT_DIGITS`` digits and keys repeated in one object are refused too. :func:`encode`
validates before it writes, so a node can never publish a document its subscribers would
refuse.
"""

from __future__ import annotations

import binascii
import json
import math
import re
import sys
from datetime import UTC, datetime
from functools import cache
from importlib import resources
from typing import Any

import jsonschema_rs
import numpy as np
import numpy.typing as npt
import orjson
import pybase64

from msgs_json.errors import MessageError

__all__ = ['DEFAULT_MAX_BYTES', 'READ_VERSIONS', 'SCHEMA_VERSIONS', 'MessageError', 'decode',
           'encode', 'pack_array', 'schema', 'time_from_json', 'time_to_json', 'unpack_array']

#: Largest document accepted by default [bytes]: a forecast in time is one document, and
#: ECMWF's 51-member ensemble at 0.25 deg over the North Atlantic (201 x 401 nodes) is 44 MB
#: per valid time, 264 MB for 6 of them.
DEFAULT_MAX_BYTES = 512 * 1024 * 1024

#: The version of each schema this code writes.
SCHEMA_VERSIONS = {
    'msgs_json/EnsembleWindGrid': 3,
    'msgs_json/WindIntervalGrid': 3,
    'msgs_json/PlanRequest': 3,
    'msgs_json/TrajectoryInterval': 2,
    'msgs_json/PlanAck': 1,
}

#: The versions of each schema this code reads: the grids' version 3 added a level axis
#: (``levels_pa``, a leading level dimension, temperature), written for several levels or a
#: temperature (one level without is still written as version 2, for older readers);
#: version 2 added a time axis (``valid_times`` and a leading time dimension); version 1
#: documents are one valid time.
#: PlanRequest version 2 added airport codes (``origin``/``destination``) as the other form
#: of a route's end; version 1 documents give positions only. PlanRequest version 3 added
#: the 3-D plan's fields (aircraft, Mach, mass, objective, levels), TrajectoryInterval
#: version 2 the paths' vertical profile; the versions before are still written where a
#: request or plan has none of it (2-D), so older readers take them.
READ_VERSIONS = {
    **{name: (version,) for name, version in SCHEMA_VERSIONS.items()},
    'msgs_json/EnsembleWindGrid': (1, 2, 3),
    'msgs_json/WindIntervalGrid': (1, 2, 3),
    'msgs_json/PlanRequest': (1, 2, 3),
    'msgs_json/TrajectoryInterval': (1, 2),
}

#: Longest integer accepted [digits]: int64 needs 19; Python refuses 4300 and more.
MAX_INT_DIGITS = 40

_FLOAT32_LE = '<f4'
#: A JSON escape of a UTF-16 surrogate (a pair is fine, a lone one is no Unicode text).
_SURROGATE_ESCAPE = re.compile(r'\\u[dD][89a-fA-F]')


@cache
def schema(name: str) -> dict:
    """The JSON Schema of ``name`` (e.g. ``'msgs_json/PlanRequest'`` or ``'PlanRequest'``)."""
    short = name.removeprefix('msgs_json/')
    try:
        text = resources.files('msgs_json').joinpath('schemas', f'{short}.schema.json')
        return json.loads(text.read_text(encoding='utf-8'))
    except FileNotFoundError:
        raise MessageError(f'unknown schema {name!r}, expected one of '
                           f'{", ".join(sorted(SCHEMA_VERSIONS))}') from None


@cache
def _validator(name: str):
    # jsonschema-rs (Rust): validating a TrajectoryInterval with 34 member paths takes
    # well under 1 ms, against about 0.5 s with the pure-Python jsonschema.
    registry = jsonschema_rs.Registry([('urn:msgs_json:common', schema('common'))])
    return jsonschema_rs.Draft202012Validator(schema(name), registry=registry)


def _reject_constant(token: str):
    raise MessageError(f'{token} is not allowed in these documents (JSON has no NaN/Infinity)')


def _parse_float(token: str) -> float:
    value = float(token)
    if not math.isfinite(value):
        raise MessageError(f'number {_shown(token)} is beyond the float64 range '
                           f'(magnitude up to {sys.float_info.max:.4g})')
    return value


def _parse_int(token: str) -> int:
    if len(token.lstrip('-')) > MAX_INT_DIGITS:
        raise MessageError(f'integer of {len(token.lstrip("-"))} digits ({_shown(token)}), '
                           f'expected at most {MAX_INT_DIGITS} digits')
    return int(token)


def _unique_keys(pairs: list) -> dict:
    obj = dict(pairs)
    if len(obj) != len(pairs):
        seen = set()
        for key, _ in pairs:
            if key in seen:
                raise MessageError(f'key {_shown(key)} appears twice in one object, expected '
                                   'unique keys')
            seen.add(key)
    return obj


def _shown(value, limit: int = 60) -> str:
    """``repr(value)``, shortened to about ``limit`` characters for an error message."""
    text = repr(value)
    return text if len(text) <= limit else f'{text[:limit - 15]}...{text[-10:]} ' \
        f'({len(text)} chars)'


def _text(text, max_bytes: int) -> str:
    """The JSON text of ``text`` (str, or UTF-8 bytes), within ``max_bytes`` and all of it
    encodable as UTF-8 (no lone surrogates)."""
    if isinstance(text, (bytes, bytearray, memoryview)):
        raw = bytes(text)
        if len(raw) > max_bytes:
            raise MessageError(f'document of {len(raw)} bytes exceeds the limit of {max_bytes} '
                               'bytes')
        try:
            return raw.decode('utf-8')
        except UnicodeDecodeError as exc:
            raise MessageError(f'not valid UTF-8 text: {exc}') from None
    if not isinstance(text, str):
        raise MessageError(f'document is a {type(text).__name__}, expected JSON text (str or '
                           'UTF-8 bytes)')
    if len(text) > max_bytes:
        raise MessageError(f'document of {len(text)} bytes exceeds the limit of {max_bytes} bytes')
    if not text.isascii():  # O(1); only then can it hold a lone surrogate
        try:
            size = len(text.encode('utf-8'))
        except UnicodeEncodeError as exc:
            raise MessageError(f'text holds the lone surrogate {text[exc.start]!r} at character '
                               f'{exc.start}, expected Unicode text that UTF-8 can encode') \
                from None
        if size > max_bytes:
            raise MessageError(f'document of {size} bytes exceeds the limit of {max_bytes} '
                               'bytes')
    return text


def _check_strings(doc) -> None:
    """Refuse lone surrogates that JSON escapes (``"\\ud800"``) put into keys and strings."""
    stack = [(doc, '')]
    while stack:
        node, where = stack.pop()
        items = node.items() if isinstance(node, dict) else enumerate(node)  # dict or list
        for key, value in items:
            here = f'{where}/{key}' if where else str(key)
            for text in (key, value):
                if isinstance(text, str):
                    try:
                        text.encode('utf-8')
                    except UnicodeEncodeError as exc:
                        raise MessageError(
                            f'at {_shown(here)}: {_shown(text)} holds the lone surrogate '
                            f'{text[exc.start]!r}, expected Unicode text that UTF-8 can '
                            'encode') from None
            if isinstance(value, (dict, list)):
                stack.append((value, here))


def decode(text: str | bytes, expected: str | None = None,
           max_bytes: int = DEFAULT_MAX_BYTES) -> dict:
    """Parse and validate a document; ``expected`` is the schema it must have, if any.

    Parameters
    ----------
    text : str or bytes
        The JSON text (bytes must be UTF-8).
    expected : str, optional
        The schema the document must name (``'msgs_json/PlanRequest'``).
    max_bytes : int
        Largest text accepted [bytes].

    Returns
    -------
    dict
        The document, valid against its schema.

    Raises
    ------
    MessageError
        The only error, whatever ``text`` is, with what is wrong: no str or bytes, size, not
        UTF-8, lone surrogates, JSON syntax, nesting deeper than the parser allows,
        NaN/Infinity, numbers beyond float64 or integers of more than ``MAX_INT_DIGITS``
        digits, a key twice in one object, schema name or version, the first schema
        violation (with its JSON path).
    """
    text = _text(text, max_bytes)
    try:
        doc = json.loads(text, parse_constant=_reject_constant, parse_float=_parse_float,
                         parse_int=_parse_int, object_pairs_hook=_unique_keys)
    except MessageError:
        raise
    except json.JSONDecodeError as exc:
        raise MessageError(f'not valid JSON: {exc}') from None
    except RecursionError:
        raise MessageError(f'not valid JSON: nested deeper than the parser allows (about '
                           f'{sys.getrecursionlimit()} levels; the pipeline writes 5)') from None
    except (ValueError, TypeError, OverflowError) as exc:
        raise MessageError(f'not valid JSON: {exc}') from None
    if not isinstance(doc, dict):
        raise MessageError(f'document is a JSON {type(doc).__name__}, expected an object')
    if _SURROGATE_ESCAPE.search(text):
        _check_strings(doc)
    name = doc.get('schema')
    if expected is not None and name != expected:
        raise MessageError(f'schema {_shown(name)}, expected {expected!r}')
    if not isinstance(name, str) or name not in SCHEMA_VERSIONS:
        raise MessageError(f'schema {_shown(name)} is unknown, expected one of '
                           f'{", ".join(sorted(SCHEMA_VERSIONS))}')
    version = doc.get('version')
    if isinstance(version, bool) or version not in READ_VERSIONS[name]:
        supported = ', '.join(str(v) for v in READ_VERSIONS[name])
        raise MessageError(f'{name} version {_shown(version)}, this reader supports version '
                           f'{supported}')
    _validate(name, doc)
    return doc


def encode(doc: dict, max_bytes: int = DEFAULT_MAX_BYTES, *,
           validated_as: dict | None = None) -> str:
    """Validate ``doc`` against its schema and serialise it (compact JSON, UTF-8 as it is).

    ``doc`` may hold numpy arrays where the schema has arrays of numbers, written as JSON
    arrays; the schema is then checked on ``validated_as``, the same document with each
    array cut to a few items as lists, and the caller has checked every item of each array
    against the schema's rules for them (``interval_planner.wire.encode_result`` does this
    for the paths of a result: building and validating the lists cost more than planning).

    Raises
    ------
    MessageError
        The schema is unknown or refuses the document, a number is NaN or infinite, or the
        text exceeds ``max_bytes`` (UTF-8 bytes).
    """
    name = doc.get('schema')
    if name not in SCHEMA_VERSIONS:
        raise MessageError(f'schema {name!r} is unknown, expected one of '
                           f'{", ".join(sorted(SCHEMA_VERSIONS))}')
    if validated_as is not None and validated_as.get('schema') != name:
        raise MessageError(f'validated_as names schema {validated_as.get("schema")!r}, the '
                           f'document {name!r}')
    _validate(name, doc if validated_as is None else validated_as)
    text, size = _dumps(doc, name)
    if size > max_bytes:
        raise MessageError(f'{name} of {size} bytes exceeds the limit of {max_bytes} bytes')
    return text


def _dumps(doc: dict, name: str) -> tuple[str, int]:
    """The compact JSON of a document and its size in UTF-8 bytes, field by field with orjson
    (Rust: a result's thousands of floats in a tenth of the time of ``json.dumps``). orjson
    writes NaN and Infinity as null, so a field whose text holds a null is looked through for
    them; what orjson does not write (integers beyond 64 bits, lone surrogates, keys that are
    no strings, arrays that are no contiguous block) is written by ``json.dumps``, and
    dataclasses and datetimes (which orjson would write) are refused there, as they are no
    JSON. The base64 of an array that :func:`pack_array` packed goes into the text as it is
    (it is ASCII without a character to escape), so that a forecast's hundreds of MB are
    copied once, into the one str (orjson, a join of bytes and their decoding would copy
    them three times)."""
    pieces: list[bytes | str] = []
    try:
        for key, value in doc.items():
            if not isinstance(key, str):
                raise orjson.JSONEncodeError(f'key {key!r} is no string')
            data = _own_base64(value)
            text = orjson.dumps(value if data is None else {**value, 'data': ''},
                                option=_ORJSON_OPTIONS)
            if b'null' in text and _non_finite(value):
                raise MessageError(f'{name}: {key} holds NaN or Infinity, which JSON cannot '
                                   'carry')
            pieces += [orjson.dumps(key), b':']
            pieces += [text] if data is None else [text[:-2], data, text[-2:]]
            pieces.append(b',')
    except orjson.JSONEncodeError:
        try:
            written = json.dumps(doc, allow_nan=False, separators=(',', ':'),
                                 default=_array_as_list)
        except (ValueError, TypeError) as exc:
            raise MessageError(f'{name}: {exc}') from None
        return written, len(written.encode('utf-8'))
    if pieces:
        pieces[-1] = b'}'
    pieces = [b'{', *pieces] if pieces else [b'{}']
    size = sum(len(p) for p in pieces)  # (the base64 is ASCII: one byte a character)
    run: list[bytes] = []  # the small pieces between two base64 texts, decoded together
    texts: list[str] = []
    for piece in [*pieces, '']:
        if isinstance(piece, bytes):
            run.append(piece)
        else:
            texts += [b''.join(run).decode('utf-8'), piece]
            run = []
    return ''.join(texts), size


def _own_base64(value: object) -> str | None:
    """The base64 text of a packed array as :func:`pack_array` made it (keys ``dtype``,
    ``shape``, ``data`` in that order, ``data`` still the text it wrote), or None."""
    if type(value) is _Packed and list(value) == ['dtype', 'shape', 'data'] \
            and value['data'] is value.base64:
        return value.base64
    return None


class _Packed(dict):
    """A packed array as :func:`pack_array` returns it: a dict, which also holds the base64
    text it wrote (ASCII of ``A-Za-z0-9+/=`` only), so that :func:`_dumps` can tell it from
    a ``data`` put there afterwards and copy it into the text without looking through it."""

    __slots__ = ('base64',)
    base64: str


#: numpy arrays and scalars written as JSON; dataclasses and datetimes left to json.dumps,
#: which refuses them (orjson would write them).
_ORJSON_OPTIONS = (orjson.OPT_SERIALIZE_NUMPY | orjson.OPT_PASSTHROUGH_DATACLASS
                   | orjson.OPT_PASSTHROUGH_DATETIME)


def _array_as_list(value: object) -> object:
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f'Object of type {type(value).__name__} is not JSON serializable')


def _non_finite(value: object) -> bool:
    """Whether a number anywhere in ``value`` (dicts, lists, tuples, numpy arrays and
    scalars) is NaN or infinite."""
    stack = [value]
    while stack:
        x = stack.pop()
        if isinstance(x, float | np.floating):
            if not math.isfinite(float(x)):
                return True
        elif isinstance(x, np.ndarray):
            if x.dtype.kind == 'f' and not np.isfinite(x).all():
                return True
        elif isinstance(x, dict):
            stack.extend(x.values())
        elif isinstance(x, list | tuple):
            stack.extend(x)
    return False


def _validate(name, doc):
    try:
        validator = _validator(name)
        if validator.is_valid(doc):  # a fifth faster than looking for the first error
            return
        error = next(iter(validator.iter_errors(doc)), None)
    except (ValueError, TypeError, OverflowError, RecursionError) as exc:
        raise MessageError(f'{name}: cannot be validated ({_shown(exc, 200)})') from None
    if error is not None:
        where = '/'.join(str(p) for p in error.instance_path) or '(document)'
        message = error.message  # it quotes the value: shorten a long one, keep the reason
        if len(message) > 300:
            message = f'{message[:60]} ... {message[-200:]}'
        raise MessageError(f'{name}: at {where}: {message}')


def time_to_json(when: datetime | None) -> str | None:
    """A ``valid_time`` field: ISO 8601 with its offset, or null."""
    return when.isoformat() if when is not None else None


def valid_times_of(doc: dict) -> list:
    """A grid document's ``valid_times``, checked against its ``valid_time`` (the first of
    them): the rule of every grid document with a time axis.

    Raises
    ------
    MessageError
        ``valid_time`` is not the first of ``valid_times``.
    KeyError, IndexError, TypeError
        Either is missing or not a list (the callers report them as a malformed document).
    """
    times = doc['valid_times']
    if times[0] != doc['valid_time']:
        raise MessageError(f"valid_time {doc['valid_time']!r} is not the first of "
                           f'valid_times ({times[0]!r})')
    return times


def one_level(stack: tuple, schema: str, levels_pa: object) -> Any:
    """The one level of a grid document's stack where a one-level model is asked for.

    Raises
    ------
    MessageError
        The document holds several levels.
    """
    if len(stack) > 1:
        raise MessageError(f'{schema}: holds {len(stack)} pressure levels ({levels_pa} Pa), '
                           'expected one: read it as a stack (doc_to_stack)')
    return stack[0]


def time_from_json(text: str | None) -> datetime | None:
    """The datetime of a ``valid_time`` field, timezone-aware (without an offset: UTC);
    MessageError if it is no ISO 8601 time."""
    if text is None:
        return None
    if not isinstance(text, str):
        raise MessageError(f'valid_time {_shown(text)} is a {type(text).__name__}, expected an '
                           'ISO 8601 time or null')
    try:
        when = datetime.fromisoformat(text)
    except ValueError:
        raise MessageError(f'valid_time {_shown(text)} is not an ISO 8601 time, expected e.g. '
                           "'2016-01-09T00:00:00+00:00'") from None
    # The schema asks for an offset; one left out is read as UTC, so times compare.
    if when.tzinfo is None:
        return when.replace(tzinfo=UTC)
    try:
        when.astimezone(UTC)
    except OverflowError:
        raise MessageError(f'valid_time {_shown(text)} is out of range in UTC, expected a time '
                           'between years 1 and 9999') from None
    return when


def pack_array(values: npt.ArrayLike, round_to: str = 'nearest') -> dict:
    """A numeric array as ``{dtype, shape, data}`` (base64 of little-endian float32).

    ``round_to`` is ``'nearest'``, or ``'down'``/``'up'`` to round every value towards minus
    or plus infinity, so that a lower (upper) bound stays a bound after the cast.
    """
    if round_to not in ('nearest', 'down', 'up'):
        raise ValueError(f"round_to={round_to!r}, expected 'nearest', 'down' or 'up'")
    x = np.asarray(values)
    if x.dtype == np.float32:  # exact already: no rounding, no float64 copy
        x32 = x
    else:
        x = np.asarray(x, dtype=np.float64)
        with np.errstate(over='ignore'):  # beyond float32: inf, refused below
            x32 = x.astype(_FLOAT32_LE)
        if round_to == 'down':
            x32 = np.where(x32.astype(np.float64) > x, np.nextafter(x32, np.float32(-np.inf)),
                           x32)
        elif round_to == 'up':
            x32 = np.where(x32.astype(np.float64) < x, np.nextafter(x32, np.float32(np.inf)),
                           x32)
    # Checked after the cast: a finite float64 beyond float32's range would become inf.
    if not np.all(np.isfinite(x32)):
        raise MessageError(f'array of shape {x.shape} holds non-finite values (or values '
                           'beyond float32)')
    data = np.ascontiguousarray(x32, dtype=_FLOAT32_LE)
    packed = _Packed(dtype=_FLOAT32_LE, shape=list(x.shape),
                     data=pybase64.b64encode_as_string(data.data))  # (str: no copy of bytes)
    packed.base64 = packed['data']
    return packed


def unpack_array(obj: dict, name: str, shape: tuple | None = None) -> np.ndarray:
    """The float64 array of a packed array; ``shape`` is the one it must have, if known.

    Raises
    ------
    MessageError
        The only error: ``obj`` is no packed float32 array, its shape is not ``shape``, its
        data is not base64 of exactly that many values, or a value is not finite.
    """
    if not isinstance(obj, dict) or obj.get('dtype') != _FLOAT32_LE \
            or not isinstance(obj.get('shape'), list) or not isinstance(obj.get('data'), str):
        raise MessageError(f'{name} is {_shown(obj)}, expected {{"dtype": "<f4", "shape": '
                           '[...], "data": base64}')
    declared = tuple(obj['shape'])
    if not all(isinstance(n, int) and not isinstance(n, bool) and n >= 0 for n in declared):
        raise MessageError(f'{name} has shape {_shown(obj["shape"])}, expected integers >= 0')
    if shape is not None and declared != tuple(shape):
        raise MessageError(f'{name} has shape {list(declared)}, expected {list(shape)}')
    try:
        raw = pybase64.b64decode(obj['data'], validate=True)
    except (binascii.Error, ValueError) as exc:
        raise MessageError(f'{name}: data is not valid base64 ({exc})') from None
    expected_bytes = math.prod(declared) * 4
    if len(raw) != expected_bytes:
        raise MessageError(f'{name}: data holds {len(raw)} bytes, shape {list(declared)} of '
                           f'float32 needs {expected_bytes}')
    values = np.frombuffer(raw, dtype=_FLOAT32_LE).reshape(declared).astype(np.float64)
    if not np.all(np.isfinite(values)):
        raise MessageError(f'{name} holds {int((~np.isfinite(values)).sum())} non-finite values')
    return values
