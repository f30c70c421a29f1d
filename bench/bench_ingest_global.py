"""Benchmark: ingest of a global ECMWF-open-data-shaped ensemble (target <= 5 s, 1.5 GB).

Writes, with ecCodes, a global 0.25 deg (721 x 1440, longitudes 0..359.75) u/v file at
250 hPa with 51 members (control + 50 perturbed, GRIB2 product template 1) and 6 steps
(0..30 h by 6 h), 16 bits per value, into a temporary directory (not kept: about 1.3 GB).
The winds are a jet with a per-member and per-step offset; their values do not matter to
the timing, only the decoding does.

Measured twice in the same run, once per GRIB decoder (``WIND_INGEST_GRIB_DECODER``:
``eccodes``, ecCodes decodes every value; ``auto``, the default, the crop decoder unpacks only
the crop of simple-packed fields), each in a fresh process for the read (so that its peak
memory is its own): reading the
file through :func:`wind_ingest.load.load_forecast` (reader children decode the
messages, two or more at once on a machine of several cores, and send only the crop),
cropped to the North Atlantic (20..70 N, 80 W..20 E), and encoding the series as the one
EnsembleWindGrid document (version 2, every step) that wind_ingest_node publishes
(``msgs_json.encode``). Printed: the wall time and the CPU time of
the read and of the encoding; the peak memory of all the processes together (the reading
process, the reader helper and its children), sampled every 20 ms as the sum of their
resident sets (RSS, which counts pages the forked children share with the helper once in
each) and of their proportional sets (PSS, shared pages split between them), and the peak
resident memory of the reading process and of its largest reader process; the floors any
reader pays: the time to read the file's raw bytes, and ecCodes' decoding of every message in
one process (its CPU time, split over the cores, bounds from below a read that decodes every
value with ecCodes); and the CPU time
the machine lost to other guests of its host during the read (``steal`` in /proc/stat), which
stretches the wall times of a shared machine, and its load average before and after.

Run: ``.venv/bin/python bench/bench_ingest_global.py [--keep DIR]``.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
from benchlib import cpu_ticks

N_MEMBERS, STEPS_H, STEP_DEG = 51, (0, 6, 12, 18, 24, 30), 0.25
AREA = (20.0, 70.0, -80.0, 20.0)
TARGET_S, TARGET_BYTES = 5.0, 1.5e9
#: The decoders compared, one read each in the same run (wind_ingest.backends.grib_values).
DECODER_ENV = 'WIND_INGEST_GRIB_DECODER'
MODES = ('eccodes', 'auto')
MODE_WORDS = {'eccodes': 'ecCodes decodes every value (the reader before the crop decoder)',
              'auto': 'the default: the crop decoder unpacks only the crop of simple-packed '
                      'fields'}


def write_file(path: Path) -> None:
    """The global 51-member, 6-step u/v file, written with ecCodes."""
    import eccodes

    nj, ni = int(180 / STEP_DEG) + 1, int(360 / STEP_DEG)
    lat = np.linspace(90.0, -90.0, nj)
    jet = 40.0 * np.exp(-((lat - 45.0) / 12.0) ** 2)[:, None] * np.ones(ni)
    template = eccodes.codes_grib_new_from_samples('regular_ll_pl_grib2')
    for key, value in (('Ni', ni), ('Nj', nj), ('latitudeOfFirstGridPointInDegrees', 90.0),
                       ('latitudeOfLastGridPointInDegrees', -90.0),
                       ('longitudeOfFirstGridPointInDegrees', 0.0),
                       ('longitudeOfLastGridPointInDegrees', 360.0 - STEP_DEG),
                       ('iDirectionIncrementInDegrees', STEP_DEG),
                       ('jDirectionIncrementInDegrees', STEP_DEG),
                       ('centre', 'ecmf'), ('dataDate', 20240101), ('dataTime', 0),
                       ('typeOfLevel', 'isobaricInhPa'), ('level', 250),
                       ('productDefinitionTemplateNumber', 1), ('bitsPerValue', 16)):
        eccodes.codes_set(template, key, value)
    with open(path, 'wb') as f:
        for k, step in enumerate(STEPS_H):
            for name, scale in (('u', 1.0), ('v', 0.2)):
                for member in range(N_MEMBERS):
                    h = eccodes.codes_clone(template)
                    eccodes.codes_set(h, 'shortName', name)
                    eccodes.codes_set(h, 'typeOfEnsembleForecast', 3 if member else 1)
                    eccodes.codes_set(h, 'number', member)
                    eccodes.codes_set(h, 'step', step)
                    values = scale * jet * (1.0 + 0.02 * k) + 0.05 * member
                    eccodes.codes_set_double_array(h, 'values', values.ravel())
                    eccodes.codes_write(h, f)
                    eccodes.codes_release(h)
    eccodes.codes_release(template)


_READ = r'''
import json, resource, sys, time
from msgs_json import encode
from wind_ingest import Area
from wind_ingest.backends.isolate import _helper
from wind_ingest.load import load_forecast
from wind_ingest.wire import ensemble_to_doc
path, area = sys.argv[1], Area(*json.loads(sys.argv[2]))
def cpu():
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime
t0, c0 = time.perf_counter(), cpu()
series = load_forecast(path, 250, area)
t1, c1 = time.perf_counter(), cpu()
size = len(encode(ensemble_to_doc(series)))  # what wind_ingest_node publishes: one document
t2, c2 = time.perf_counter(), cpu()
_helper.stop()  # waited for: its peak (and its children's) joins RUSAGE_CHILDREN
kids = resource.getrusage(resource.RUSAGE_CHILDREN)
print(json.dumps({
    'read_s': t1 - t0, 'encode_s': t2 - t1, 'read_cpu_s': c1 - c0, 'encode_cpu_s': c2 - c1,
    'readers_cpu_s': kids.ru_utime + kids.ru_stime, 'steps': series.n_steps,
    'shape': list(series.shape), 'encoded_bytes': size,
    'self_peak_bytes': resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024,
    'reader_peak_bytes': kids.ru_maxrss * 1024}))
'''

#: ecCodes alone: every message decoded (``codes_get_values``) in one process, nothing kept.
_FLOOR = r'''
import json, resource, sys, time
import eccodes
t = time.perf_counter()
with open(sys.argv[1], 'rb') as f:
    while (h := eccodes.codes_grib_new_from_file(f)) is not None:
        eccodes.codes_get_values(h)
        eccodes.codes_release(h)
r = resource.getrusage(resource.RUSAGE_SELF)
print(json.dumps({'wall_s': time.perf_counter() - t, 'cpu_s': r.ru_utime + r.ru_stime}))
'''


def _tree(pid: int) -> list[int]:
    """``pid`` and its descendants (Linux /proc)."""
    out, todo = [], [pid]
    while todo:
        p = todo.pop()
        out.append(p)
        try:
            for task in os.listdir(f'/proc/{p}/task'):
                with open(f'/proc/{p}/task/{task}/children') as f:
                    todo.extend(int(c) for c in f.read().split())
        except OSError:
            pass
    return out


def _memory(pids: list[int]) -> tuple[int, int]:
    """(sum of RSS, sum of PSS) of the processes [bytes]; gone ones count nothing."""
    rss = pss = 0
    for p in pids:
        try:
            with open(f'/proc/{p}/smaps_rollup') as f:
                for line in f:
                    if line.startswith(('Rss:', 'Pss:')):
                        kb = int(line.split()[1]) * 1024
                        rss, pss = (rss + kb, pss) if line[0] == 'R' else (rss, pss + kb)
        except (OSError, ValueError):
            pass
    return rss, pss


def _run_sampled(argv: list[str], env: dict) -> tuple[dict, int, int, float]:
    """Run the read script; (its result, peak summed RSS, peak summed PSS, steal share)."""
    peak = [0, 0]
    s0, a0 = cpu_ticks()
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=env)
    done = threading.Event()

    def sample():
        while not done.wait(0.02):
            rss, pss = _memory(_tree(proc.pid))
            peak[0], peak[1] = max(peak[0], rss), max(peak[1], pss)

    sampler = threading.Thread(target=sample, daemon=True)
    sampler.start()
    out, err = proc.communicate()
    done.set()
    sampler.join()
    s1, a1 = cpu_ticks()
    if proc.returncode:
        raise SystemExit(f'the read failed:\n{err}')
    return (json.loads(out.strip().splitlines()[-1]), peak[0], peak[1],
            (s1 - s0) / max(a1 - a0, 1))


def main() -> None:
    keep = sys.argv[sys.argv.index('--keep') + 1] if '--keep' in sys.argv else None
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(keep or tmp) / 'global_0p25_ens51_6steps_uv250.grib2'
        if not path.exists():
            t = time.perf_counter()
            write_file(path)
            print(f'wrote {path.name}: {path.stat().st_size / 1e9:.2f} GB, '
                  f'{N_MEMBERS * len(STEPS_H) * 2} messages in {time.perf_counter() - t:.1f} s')
        t = time.perf_counter()
        with open(path, 'rb') as f:
            while f.read(1 << 24):
                pass
        raw_s = time.perf_counter() - t
        env = {**os.environ, 'PYTHONPATH': os.pathsep.join(sys.path)}
        load_before = _loadavg()
        floor = json.loads(subprocess.run([sys.executable, '-c', _FLOOR, str(path)],
                                          capture_output=True, text=True, env=env,
                                          check=True).stdout.strip().splitlines()[-1])
        runs = {mode: _run_sampled([sys.executable, '-c', _READ, str(path), json.dumps(AREA)],
                                   {**env, DECODER_ENV: mode})
                for mode in MODES}
        load_after = _loadavg()
    cores = len(os.sched_getaffinity(0))
    first = runs[MODES[0]][0]
    print(f"crop {AREA}: {first['steps']} steps x {first['shape']} (members, lat, lon)")
    print(f'load average (1, 5, 15 min) before {load_before}, after {load_after}; {cores} cores')
    print(f"raw bytes read (floor)   {raw_s:7.2f} s")
    print(f"ecCodes decode, 1 process {floor['wall_s']:6.2f} s  (CPU {floor['cpu_s']:.2f} s: "
          f"{floor['cpu_s'] / cores:.2f} s on {cores} cores, the floor of a read that decodes "
          'every value with ecCodes)')
    totals = {}
    for mode, (r, rss_sum, pss_sum, steal) in runs.items():
        total = totals[mode] = r['read_s'] + r['encode_s']
        peak = r['self_peak_bytes'] + r['reader_peak_bytes']
        print(f'{DECODER_ENV}={mode}: {MODE_WORDS[mode]}')
        print(f"  load_forecast     {r['read_s']:7.2f} s  (CPU: reading process "
              f"{r['read_cpu_s']:.2f} s, readers {r['readers_cpu_s']:.2f} s)")
        print(f"  encode, one document        {r['encode_s']:5.2f} s  "
              f"({r['steps']} steps, {r['encoded_bytes'] / 1e6:.0f} MB; CPU "
              f"{r['encode_cpu_s']:.2f} s)")
        print(f"  total                    {total:7.2f} s  (target <= {TARGET_S:g} s: "
              f"{'met' if total <= TARGET_S else 'NOT met'})")
        print(f"  CPU stolen by the host   {100 * steal:6.0f} %  (of the machine's CPU time "
              'during the read; wall times stretch with it)')
        print(f"  peak memory, all processes together (sampled): RSS {rss_sum / 1e9:.2f} GB, "
              f"PSS {pss_sum / 1e9:.2f} GB (target <= {TARGET_BYTES / 1e9:g} GB: "
              f"{'met' if max(rss_sum, peak) <= TARGET_BYTES else 'NOT met'})")
        print(f"  peak RSS: reading process {r['self_peak_bytes'] / 1e9:.2f} GB, largest "
              f"reader process {r['reader_peak_bytes'] / 1e9:.2f} GB, sum {peak / 1e9:.2f} GB")
    read = [runs[m][0]['read_s'] for m in MODES]
    readers = [runs[m][0]['readers_cpu_s'] for m in MODES]
    print(f'{MODES[1]} against {MODES[0]}: total x{totals[MODES[1]] / totals[MODES[0]]:.2f}, '
          f'read x{read[1] / read[0]:.2f}, readers CPU x{readers[1] / readers[0]:.2f}')


def _loadavg() -> str:
    try:
        with open('/proc/loadavg') as f:
            return ' '.join(f.read().split()[:3])
    except OSError:
        return 'unknown'


if __name__ == '__main__':
    from benchlib import answer_help

    answer_help(__doc__)
    main()
