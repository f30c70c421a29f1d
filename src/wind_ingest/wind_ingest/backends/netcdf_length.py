"""Whether a NetCDF file is as long as its own header says (NetCDF-3 and HDF5), before the
library reads it: a truncated file is refused with the sizes, never a crash of netCDF4 (for
:mod:`wind_ingest.backends.netcdf`)."""

from __future__ import annotations

import os
from typing import BinaryIO

import numpy as np

from wind_ingest.backends.isolate import open_regular
from wind_ingest.errors import ForecastFileError, TruncatedFileError

# NetCDF-3 header (https://docs.unidata.ucar.edu/netcdf-c/current/file_format_specifications.html)
_NC_DIMENSION, _NC_VARIABLE, _NC_ATTRIBUTE = 10, 11, 12
_NC_TYPE_BYTES = {1: 1, 2: 1, 3: 2, 4: 4, 5: 4, 6: 8, 7: 1, 8: 2, 9: 4, 10: 8, 11: 8}
_HDF5_SIGNATURE = b'\x89HDF\r\n\x1a\n'


class _Header:
    """Big-endian reads from a NetCDF-3 header; running past the end is truncation."""

    def __init__(self, f, path, size, version):
        self.f, self.path, self.size = f, path, size
        self.count_bytes = 8 if version == 5 else 4  # NON_NEG: counts, lengths, sizes
        self.offset_bytes = 4 if version == 1 else 8  # OFFSET: a variable's begin

    def read(self, n):
        data = self.f.read(n)
        if len(data) < n:
            raise TruncatedFileError(
                f'{self.path}: truncated: the header runs past the end of the file '
                f'({self.size} bytes)')
        return data

    def uint(self, n):
        return int.from_bytes(self.read(n), 'big')

    def count(self, min_item_bytes):
        """An element count that the rest of the file could hold."""
        n = self.uint(self.count_bytes)
        if n * min_item_bytes > self.size:
            raise ForecastFileError(
                f'{self.path}: corrupt NetCDF header: {n} items, more than a file of '
                f'{self.size} bytes holds')
        return n

    def name(self):
        n = self.count(1)
        self.read(n + (-n) % 4)

    def tag_list(self, tag, min_item_bytes):
        got = self.uint(4)
        n = self.count(min_item_bytes)
        if got not in (0, tag) or (got == 0 and n):
            raise ForecastFileError(
                f'{self.path}: corrupt NetCDF header: list tag {got}, expected {tag} or 0')
        return n

    def attributes(self):
        for _ in range(self.tag_list(_NC_ATTRIBUTE, 12)):
            self.name()
            nc_type = self.nc_type()
            n = self.count(_NC_TYPE_BYTES[nc_type])
            length = n * _NC_TYPE_BYTES[nc_type]
            self.read(length + (-length) % 4)

    def nc_type(self):
        nc_type = self.uint(4)
        if nc_type not in _NC_TYPE_BYTES:
            raise ForecastFileError(
                f'{self.path}: corrupt NetCDF header: type code {nc_type}, expected 1 to 11')
        return nc_type


def netcdf_needed_bytes(f: BinaryIO, path: str, size: int) -> int | None:
    """The length [bytes] a NetCDF file must have by its own header, or None when the header
    does not say (HDF5 with a user block, a NetCDF-3 file being streamed).

    NetCDF-3 (CDF-1, CDF-2, CDF-5): the end of the last variable's data, from each
    variable's begin offset, its dimensions and type, and the number of records. NetCDF-4:
    the HDF5 superblock's end-of-file address.

    Parameters
    ----------
    f : binary file
        Open at its start.
    path : str
        Named by errors.
    size : int
        The file's length [bytes].

    Raises
    ------
    TruncatedFileError
        When the header itself runs past the end of the file.
    ForecastFileError
        For a header that contradicts itself (counts larger than the file, unknown types).
    """
    magic = f.read(8)
    if magic.startswith(_HDF5_SIGNATURE):
        return _hdf5_needed_bytes(f, path, size)
    is_cdf = magic[:3] == b'CDF' and len(magic) > 3 and magic[3] in (1, 2, 5)
    if len(magic) < 8 and (is_cdf or _HDF5_SIGNATURE.startswith(magic[:4])):
        raise TruncatedFileError(f'{path}: truncated: the header runs past the end of the '
                                 f'file ({size} bytes)')
    if not is_cdf:
        return None
    h = _Header(f, path, size, magic[3])
    numrecs = int.from_bytes(magic[4:8] + (h.read(4) if magic[3] == 5 else b''), 'big')
    streaming = numrecs == (1 << (8 * h.count_bytes)) - 1
    dims = []
    for _ in range(h.tag_list(_NC_DIMENSION, 8)):
        h.name()
        dims.append(h.uint(h.count_bytes))
    h.attributes()
    record_vars, ends = [], [f.tell()]
    for _ in range(h.tag_list(_NC_VARIABLE, 16)):
        h.name()
        dimids = [h.uint(h.count_bytes) for _ in range(h.count(h.count_bytes))]
        if any(d >= len(dims) for d in dimids):
            raise ForecastFileError(
                f'{path}: corrupt NetCDF header: dimension id {max(dimids)} of '
                f'{len(dims)} dimensions')
        h.attributes()
        item = _NC_TYPE_BYTES[h.nc_type()]
        h.uint(h.count_bytes)  # vsize: recomputed below (it overflows for large variables)
        begin = h.uint(h.offset_bytes)
        is_record = bool(dimids) and dims[dimids[0]] == 0
        shape = [dims[d] for d in (dimids[1:] if is_record else dimids)]
        nbytes = item * int(np.prod(shape, dtype=object))
        if is_record:
            record_vars.append((begin, nbytes))
        else:
            ends.append(begin + nbytes)
    if record_vars and numrecs and not streaming:
        if len(record_vars) == 1:
            record_bytes = record_vars[0][1]  # a single record variable is not padded
        else:
            record_bytes = sum(n + (-n) % 4 for _, n in record_vars)
        ends.extend(begin + (numrecs - 1) * record_bytes + n for begin, n in record_vars)
    return max(ends)


def _hdf5_needed_bytes(f, path, size):
    """Base address + end-of-file address of an HDF5 superblock at offset 0 (versions 0 to 3:
    https://docs.hdfgroup.org/hdf5/develop/_f_m_t3.html#Superblock)."""
    head = f.read(8)  # the 8 bytes after the signature
    if len(head) == 8 and head[0] in (0, 1):
        width = head[5]  # size of offsets
        skip = 8 + (4 if head[0] == 1 else 0)  # B-tree K values, flags [, indexed K]
        rest = f.read(skip + 3 * width)
        base, eof = rest[skip:skip + width], rest[skip + 2 * width:skip + 3 * width]
    elif len(head) == 8 and head[0] in (2, 3):
        width = head[1]  # the base address starts in head[4:8]
        rest = f.read(3 * width - 4)
        base = (head[4:] + rest)[:width]
        eof = rest[2 * width - 4:3 * width - 4]
    elif len(head) == 8:
        return None  # a later superblock version: HDF5 checks it itself
    else:
        base = eof = b''
        width = 8
    if width not in (2, 4, 8, 16):
        raise ForecastFileError(f'{path}: corrupt HDF5 superblock: offsets of {width} bytes, '
                                'expected 2, 4, 8 or 16')
    if len(eof) < width:
        raise TruncatedFileError(f'{path}: truncated: the HDF5 superblock runs past the end '
                                 f'of the file ({size} bytes)')
    undefined = (1 << (8 * width)) - 1
    base, eof = int.from_bytes(base, 'little'), int.from_bytes(eof, 'little')
    return None if undefined in (base, eof) else base + eof


def check_netcdf_length(path: str | os.PathLike) -> None:
    """Refuse a NetCDF file shorter than its own header says.

    Raises
    ------
    NotAFileError, ForecastFileError
        As :func:`wind_ingest.backends.isolate.open_regular` (``PATH: cannot open as NetCDF
        (...)``).
    TruncatedFileError
        ``PATH: truncated: header needs N bytes, file has M``.
    """
    path = os.fspath(path)
    with open_regular(path, 'cannot open as NetCDF') as f:
        size = os.fstat(f.fileno()).st_size
        needed = netcdf_needed_bytes(f, path, size)
    if needed is not None and needed > size:
        raise TruncatedFileError(
            f'{path}: truncated: header needs {needed} bytes, file has {size}')
