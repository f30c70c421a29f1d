"""Benchmark: packing and unpacking a global-ingest-sized wind array (msgs_json.pack_array /
unpack_array), with the standard library's base64 (the baseline) and with pybase64 (SIMD,
what the codec uses), in the same run.

The array: 6 steps x 51 members x 201 x 401 nodes of float32 (99 MB, 132 MB of base64: one
wind component of the global bench's document). Best of three of each.

Run: ``.venv/bin/python bench/bench_base64.py``.
"""

from __future__ import annotations

import base64
import time

import numpy as np
import pybase64

from msgs_json import codec


def best_of(fn, n: int = 3) -> float:
    times = []
    for _ in range(n):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times)


def main() -> None:
    values = np.random.default_rng(0).normal(0.0, 20.0, (6, 51, 201, 401)).astype(np.float32)
    figures = {}
    try:
        for name, module in (('base64 (stdlib)', base64), ('pybase64', pybase64)):
            codec.pybase64 = module  # the codec's one base64 binding
            packed = codec.pack_array(values)
            figures[name] = (best_of(lambda: codec.pack_array(values)),
                             best_of(lambda p=packed: codec.unpack_array(p, 'east_mps')))
            print(f'{name:16s} pack {figures[name][0]:.3f} s, unpack {figures[name][1]:.3f} s '
                  f'({values.nbytes / 1e6:.0f} MB of float32)')
    finally:
        codec.pybase64 = pybase64
    (p0, u0), (p1, u1) = figures.values()
    print(f'pybase64 against the stdlib: pack x{p1 / p0:.2f}, unpack x{u1 / u0:.2f}')


if __name__ == '__main__':
    main()
