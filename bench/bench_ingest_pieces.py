"""Benchmark: where the global ingest's time goes, piece by piece (wall and CPU).

The file of ``bench_ingest_global.py`` (global 0.25 deg, 51 members, 6 steps, u/v at 250 hPa,
1.3 GB; written into ``--keep DIR`` if it is not there yet, else into a temporary directory),
read in this one process with the default decoders, cropped to the North Atlantic:

- the first read (a fresh process: the reader helper starts, imports ecCodes and loads its
  tables before it forks the children) and ``--repeat`` reads more with the helper warm (as
  the ingest node reads: it keeps its helper); the cold start is their difference;
- of the warm reads, the reading process' CPU in its pieces (``cProfile`` of the last one):
  receiving the children's answers, stacking the members into the series
  (``grib._assemble``), the model's checks, the join of the steps;
- the reader helper's and children's CPU, all reads together (after the helper is stopped);
- the encoding of the one EnsembleWindGrid document: ``ensemble_to_doc`` (float32, base64)
  and ``msgs_json.encode`` (validation, the text).

Printed with the load average before and after and the CPU the host stole: on a shared
machine the wall times stretch with both.

Run: ``.venv/bin/python bench/bench_ingest_pieces.py [--keep DIR] [--repeat N]``.
"""

from __future__ import annotations

import cProfile
import os
import pstats
import resource
import sys
import tempfile
import time
from functools import partial
from pathlib import Path

from benchlib import answer_help, cpu_ticks

#: The pieces of the reading process, by the functions that hold them (cumulative CPU).
PIECES = (('receiving the answers', 'frames.py', '_receive'),
          ('stacking members (grib._assemble)', 'grib.py', '_assemble'),
          ('the model\'s checks (WindEnsemble)', 'ensemble.py', '_checked'),
          ('joining the steps (concat)', 'time_axis.py', 'concat'))


def _cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def _timed(func):
    t, c = time.perf_counter(), _cpu()
    value = func()
    return value, time.perf_counter() - t, _cpu() - c


def main() -> None:
    keep = sys.argv[sys.argv.index('--keep') + 1] if '--keep' in sys.argv else None
    repeat = int(sys.argv[sys.argv.index('--repeat') + 1]) if '--repeat' in sys.argv else 2
    from bench_ingest_global import AREA, write_file

    from msgs_json import encode
    from wind_ingest import Area
    from wind_ingest.backends.isolate import _helper
    from wind_ingest.load import load_forecast
    from wind_ingest.wire import ensemble_to_doc

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(keep or tmp) / 'global_0p25_ens51_6steps_uv250.grib2'
        if not path.exists():
            write_file(path)
        load_before = os.getloadavg()
        s0, a0 = cpu_ticks()

        def read():
            return load_forecast(path, 250, Area(*AREA))

        series, cold_s, cold_cpu = _timed(read)
        del series
        warm = []
        profile = cProfile.Profile(time.process_time)  # CPU, not waiting
        for k in range(repeat):
            if k == repeat - 1:
                profile.enable()
            series, wall, cpu = _timed(read)
            profile.disable()
            warm.append((wall, cpu))
            if k < repeat - 1:
                del series
        doc, doc_s, doc_cpu = _timed(partial(ensemble_to_doc, series))
        text, enc_s, enc_cpu = _timed(partial(encode, doc))
        size = len(text)
        del text, doc
        _helper.stop()
        kids = resource.getrusage(resource.RUSAGE_CHILDREN)
        s1, a1 = cpu_ticks()
    stats = pstats.Stats(profile).stats  # type: ignore[attr-defined]
    print(f'load average before {load_before[0]:.2f}, after {os.getloadavg()[0]:.2f}; '
          f'CPU stolen {100 * (s1 - s0) / max(a1 - a0, 1):.0f} %; '
          f'{len(os.sched_getaffinity(0))} cores')
    best = min(warm)
    print(f'first read (helper cold)  {cold_s:6.2f} s  (CPU of this process {cold_cpu:.2f} s)')
    print(f'reads with the helper warm {", ".join(f"{w:.2f}" for w, _ in warm)} s  '
          f'(CPU of this process {", ".join(f"{c:.2f}" for _, c in warm)} s)')
    print(f'  cold start (first - best warm) {cold_s - best[0]:5.2f} s')
    print('  the last warm read, CPU of this process by piece (cProfile on CPU time):')
    for label, filename, function in PIECES:
        total = sum(v[3] for (f, _, name), v in stats.items()
                    if f.endswith(filename) and name == function)
        print(f'    {label:38s} {total:5.2f} s')
    print(f'reader helper and children, {repeat + 1} reads: CPU {kids.ru_utime:.2f} s user + '
          f'{kids.ru_stime:.2f} s system')
    print(f'ensemble_to_doc {doc_s:5.2f} s (CPU {doc_cpu:.2f} s); encode {enc_s:5.2f} s '
          f'(CPU {enc_cpu:.2f} s); {size / 1e6:.0f} MB')
    print(f'a fresh process, estimated: first read + encoding = '
          f'{cold_s + doc_s + enc_s:.2f} s; warm helper: {best[0] + doc_s + enc_s:.2f} s')


if __name__ == '__main__':
    answer_help(__doc__)
    main()
