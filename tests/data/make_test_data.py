"""Rebuild tests/data from the shared real forecasts (see SOURCES.md).

    .venv/bin/python tests/data/make_test_data.py [SHARED_DATA_DIR]

The GFS file is cut down to the two GRIB2 messages the tests need (geopotential height, and
the one message that carries both u and v, at 250 hPa), copied byte for byte. The two ECMWF
files are small and copied whole.
"""

import hashlib
import shutil
import struct
import sys
from pathlib import Path

import eccodes

HERE = Path(__file__).resolve().parent
GFS = 'gfs_2p5deg_20111008T00_f072_pygrib.grib2'
ECMWF = ('ecmwf_ens51_z500_20120920T00_step96_metview.grib',
         'ecmwf_oper_uv_pl_20111215T12_step12_metview.grib')


def raw_messages(path: Path):
    """(offset, bytes) of every GRIB message (edition 1 or 2) in a file."""
    data = path.read_bytes()
    offset = data.find(b'GRIB')
    while offset >= 0:
        edition = data[offset + 7]
        if edition == 2:
            length = struct.unpack('>Q', data[offset + 8:offset + 16])[0]
        else:
            length = int.from_bytes(data[offset + 4:offset + 7], 'big')
        yield offset, data[offset:offset + length]
        offset = data.find(b'GRIB', offset + length)


def fields(message: bytes):
    """(shortName, level) of every field of one message (NCEP packs u and v together)."""
    eccodes.codes_grib_multi_support_on()
    out = []
    tmp = HERE / '.one.grib'
    tmp.write_bytes(message)
    with open(tmp, 'rb') as f:
        while (h := eccodes.codes_grib_new_from_file(f)) is not None:
            out.append((eccodes.codes_get(h, 'shortName'), eccodes.codes_get(h, 'level')))
            eccodes.codes_release(h)
    tmp.unlink()
    return out


def main(shared: Path):
    keep = [msg for _, msg in raw_messages(shared / GFS)
            if any(name in ('u', 'v', 'gh') and level == 250 for name, level in fields(msg))]
    (HERE / 'gfs_250hPa_uv_gh.grib2').write_bytes(b''.join(keep))
    for name in ECMWF:
        shutil.copyfile(shared / name, HERE / name)
    for p in sorted(HERE.glob('*.grib*')):
        print(hashlib.sha256(p.read_bytes()).hexdigest(), p.name, p.stat().st_size)


if __name__ == '__main__':
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else HERE.parents[2] / 'shared' / 'data')
