"""Benchmark: decoding GRIB values with ecCodes, gribberish and the crop decoder, in one run.

Three parts, each timing the decoders on the same messages in the same process, one after
the other per message (best of ``--repeat`` per message, CPU time of the process, so that
other work on a shared machine counts less), and comparing the values with ecCodes' to the
packing precision (half the step ``2**E * 10**-D`` of the message's own binary and decimal
scale factors; ``exact``: bit for bit):

1. **packings**: one global 0.25 deg field (721 x 1440, a jet and noise), packed by ecCodes
   in each packing it writes (``grid_simple`` 16 and 12 bits, ``grid_complex``,
   ``grid_complex_spatial_differencing``, ``grid_ccsds``, ``grid_png``, ``grid_jpeg``,
   ``grid_ieee``): ecCodes' ``codes_get_values``, gribberish's ``parse_grib_array``, and
   for ``grid_simple`` the crop decoder on the North Atlantic crop of the global bench;
2. **files**: every committed GRIB file (``tests/data``, and the shared data of DATA.md when
   present), every message: ecCodes against gribberish, with the messages gribberish
   refuses or gets wrong (the NCEP u+v message: it reads the first field only);
3. **global** (``--global FILE``, e.g. the file ``bench_ingest_global.py --keep DIR``
   writes): every message of it as in 2, and the crop decoder on the bench's crop.

Run: ``.venv/bin/python bench/bench_decode.py [--repeat N] [--global FILE]``.
"""

from __future__ import annotations

import glob
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SHARED = Path('/work/shared/data')
AREA = (20.0, 70.0, -80.0, 20.0)  # as bench_ingest_global.py
PACKINGS = (('grid_simple', 16), ('grid_simple', 12), ('grid_complex', 16),
            ('grid_complex_spatial_differencing', 16), ('grid_ccsds', 16), ('grid_png', 16),
            ('grid_jpeg', 16), ('grid_ieee', 32))


def _cpu() -> float:
    return time.process_time()


def _best(fn, repeat: int):
    """(result, best CPU time [s]) of ``repeat`` calls; (None, nan) where it raises (a
    panic of a Rust library included)."""
    best, out = float('inf'), None
    for _ in range(repeat):
        t = _cpu()
        try:
            out = fn()
        except (KeyboardInterrupt, SystemExit):
            raise
        except BaseException:  # noqa: BLE001 - pyo3's PanicException is a BaseException
            return None, float('nan')
        best = min(best, _cpu() - t)
    return out, best


def _compare(ref: np.ndarray, other, half: float) -> str:
    if other is None:
        return 'failed'
    other = np.asarray(other, dtype=np.float64)
    if other.shape != ref.shape or not np.array_equal(np.isnan(ref), np.isnan(other)):
        return 'WRONG (shape or missing nodes)'
    if np.array_equal(ref, other, equal_nan=True):
        return 'exact'
    diff = float(np.nanmax(np.abs(ref - other)))
    return f'{"equal" if diff <= half else "WRONG"} ({diff / half:.2g} half-step)'


def _reference(eccodes, h) -> np.ndarray:
    values = eccodes.codes_get_values(h)
    if eccodes.codes_get(h, 'bitmapPresent'):
        values = np.where(values == eccodes.codes_get(h, 'missingValue'), np.nan, values)
    return values


def _crop_decoder(eccodes, h, fd):
    """A function decoding the bench's crop of handle ``h`` with the crop decoder, and the
    same crop of ecCodes' full field."""
    from wind_ingest import Area
    from wind_ingest.backends.grib_messages import _Decoder
    from wind_ingest.backends.grib_values import _simple_crop

    decoder = _Decoder(eccodes, 'bench', set(), None, Area(*AREA), 0, mode='eccodes')
    lat, lon, flip, crop = decoder.grid(h, 1)
    full = _reference(eccodes, h).reshape(lat.size, lon.size)
    rows, runs, _, new_lon = crop
    full = (full[::-1] if flip else full)[rows]
    want = np.concatenate([full[:, cols] for _, cols in runs], axis=1)
    return (lambda: _simple_crop(eccodes, h, fd, lat.size, lon.size, flip, crop)), want


def packings(repeat: int) -> None:
    import eccodes
    import gribberish

    from wind_ingest.backends.grib_values import packing_half_step

    ni, nj = 1440, 721
    lat = np.linspace(90.0, -90.0, nj)
    rng = np.random.default_rng(1)
    values = (40.0 * np.exp(-((lat - 45.0) / 12.0) ** 2)[:, None]
              + rng.normal(0.0, 2.0, (nj, ni))).ravel()
    template = eccodes.codes_grib_new_from_samples('regular_ll_pl_grib2')
    for key, value in (('Ni', ni), ('Nj', nj), ('latitudeOfFirstGridPointInDegrees', 90.0),
                       ('latitudeOfLastGridPointInDegrees', -90.0),
                       ('longitudeOfFirstGridPointInDegrees', 0.0),
                       ('longitudeOfLastGridPointInDegrees', 359.75),
                       ('iDirectionIncrementInDegrees', 0.25),
                       ('jDirectionIncrementInDegrees', 0.25)):
        eccodes.codes_set(template, key, value)
    print('1. packings: one 0.25 deg global field (721 x 1440), CPU ms per decode, best of '
          f'{repeat}')
    print(f"  {'packing':36s} {'bits':>4s} {'ecCodes':>8s} {'gribberish':>10s} {'ratio':>6s}"
          f"  {'gribberish values':26s} {'crop':>6s}  crop values")
    with open(os.devnull, 'w') as quiet:
        for packing, bits in PACKINGS:
            h = eccodes.codes_clone(template)
            stderr = os.dup(2)
            os.dup2(quiet.fileno(), 2)  # ecCodes complains while it repacks the sample
            try:
                eccodes.codes_set(h, 'bitsPerValue', bits)
                eccodes.codes_set(h, 'packingType', packing)
                eccodes.codes_set_double_array(h, 'values', values)
            finally:
                os.dup2(stderr, 2)
                os.close(stderr)
            message = eccodes.codes_get_message(h)
            eccodes.codes_release(h)
            h = eccodes.codes_new_from_message(message)
            half = packing_half_step(eccodes.codes_get(h, 'binaryScaleFactor'),
                                     eccodes.codes_get(h, 'decimalScaleFactor'))
            ref, t_ecc = _best(lambda h=h: _reference(eccodes, h), repeat)
            got, t_gb = _best(lambda m=message: gribberish.parse_grib_array(m, 0), repeat)
            crop = ''
            if packing == 'grid_simple':
                path = Path(os.environ.get('TMPDIR', '/tmp')) / f'bench_decode_{os.getpid()}.grib2'
                path.write_bytes(message)
                try:
                    with open(path, 'rb') as f:
                        hf = eccodes.codes_grib_new_from_file(f)
                        fn, want = _crop_decoder(eccodes, hf, f.fileno())
                        out, t_crop = _best(fn, repeat)
                        crop = f'{1e3 * t_crop:6.2f}  {_compare(want, out, half)}'
                        eccodes.codes_release(hf)
                finally:
                    path.unlink()
            print(f'  {packing:36s} {bits:4d} {1e3 * t_ecc:8.1f} {1e3 * t_gb:10.1f} '
                  f'{t_gb / t_ecc:6.2f}  {_compare(ref, got, half):26s} {crop}')
            eccodes.codes_release(h)
    eccodes.codes_release(template)


def one_file(path: str, repeat: int, crop: bool = False) -> None:
    """Every message of ``path``: ecCodes against gribberish (and the crop decoder)."""
    import eccodes
    import gribberish

    from wind_ingest.backends.grib_values import packing_half_step

    eccodes.codes_grib_multi_support_on()
    t_ecc = t_gb = t_crop = 0.0
    n = 0
    verdicts: dict[str, int] = {}
    crop_verdicts: dict[str, int] = {}
    packings_seen: set[tuple[int, str]] = set()
    offsets: set[int] = set()
    with open(path, 'rb') as f:
        fd = f.fileno()
        while (h := eccodes.codes_grib_new_from_file(f)) is not None:
            n += 1
            packings_seen.add((eccodes.codes_get(h, 'edition'),
                               eccodes.codes_get(h, 'packingType')))
            half = packing_half_step(eccodes.codes_get(h, 'binaryScaleFactor'),
                                     eccodes.codes_get(h, 'decimalScaleFactor'))
            offset = eccodes.codes_get_message_offset(h)
            message = os.pread(fd, eccodes.codes_get_message_size(h), offset)
            ref, t = _best(lambda h=h: _reference(eccodes, h), repeat)
            t_ecc += t
            got, t = _best(lambda m=message: gribberish.parse_grib_array(m, 0), repeat)
            verdict = _compare(ref, got, half).split(' (')[0]
            if offset in offsets:  # gribberish reads the first field of a message alone
                verdict = f'not the first field of its message ({verdict})'
            offsets.add(offset)
            verdicts[verdict] = verdicts.get(verdict, 0) + 1
            if got is not None:
                t_gb += t
            if crop:
                fn, want = _crop_decoder(eccodes, h, fd)
                out, t = _best(fn, repeat)
                t_crop += t
                v = _compare(want, out, half).split(' (')[0]
                crop_verdicts[v] = crop_verdicts.get(v, 0) + 1
            eccodes.codes_release(h)
    kinds = ', '.join(f'GRIB{e} {p}' for e, p in sorted(packings_seen))
    print(f'  {os.path.basename(path)}: {n} fields ({kinds})')
    print(f'    ecCodes {1e3 * t_ecc:8.1f} ms, gribberish {1e3 * t_gb:8.1f} ms (x'
          f'{t_gb / t_ecc:.2f}); gribberish values: '
          + ', '.join(f'{v} {k}' for k, v in sorted(verdicts.items())))
    if crop:
        print(f'    crop decoder, crop {AREA}: {1e3 * t_crop:8.1f} ms (x{t_crop / t_ecc:.3f} '
              'of ecCodes decoding every value); values: '
              + ', '.join(f'{v} {k}' for k, v in sorted(crop_verdicts.items())))


def main() -> None:
    repeat = int(sys.argv[sys.argv.index('--repeat') + 1]) if '--repeat' in sys.argv else 3
    packings(repeat)
    files = sorted(glob.glob(str(ROOT / 'tests' / 'data' / '*.grib*')))
    files += sorted(glob.glob(str(SHARED / '*.grib*')))
    print(f'2. files: every message, CPU ms summed over messages (best of {repeat} each)')
    for path in files:
        one_file(path, repeat)
    if '--global' in sys.argv:
        path = sys.argv[sys.argv.index('--global') + 1]
        print(f'3. global: {path}, every message (best of 1 each)')
        one_file(path, 1, crop=True)


if __name__ == '__main__':
    from benchlib import answer_help

    answer_help(__doc__)
    main()
