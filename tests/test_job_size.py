"""A job's cost is bounded before it runs (interval_planner.scheduler.job_size): the memory
estimate is an upper bound of what real plans take, within 4 times it plus 50 MB, and it
follows every setting that drives time and memory (grid steps, fan-out, stencil, members,
valid times).

Each plan runs in a process of its own, so its peak is its own: the kernels are warmed up on
a tiny case first, the peak resident memory is reset (``/proc/self/clear_refs``), and the
peak above the resident memory before planning is the plan's (tracemalloc misses numba's
allocations). ``python tests/test_job_size.py`` prints the table of estimates and peaks.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from itertools import pairwise

import numpy as np
import pytest

MB = 10**6
#: The planning area of the measured plans: the paper's (801 x 401 nodes by default), and
#: a narrow one where a large stencil's link geometry outweighs the grid (801 x 21 nodes).
PAPER = ({'lat_min_deg': 30.0, 'lat_max_deg': 70.0, 'lon_min_deg': -90.0, 'lon_max_deg': 10.0},
         ((32.0, -88.0), (68.0, 8.0)))
NARROW = ({'lat_min_deg': 30.0, 'lat_max_deg': 70.0, 'lon_min_deg': -10.0, 'lon_max_deg': -5.0},
          ((45.0, -9.5), (50.0, -5.5)))
#: name: (settings, members, valid times, numba threads (None: as many as cores), area)
CASES = {
    'paper': ({}, 0, 1, None, PAPER),
    'fanout 40': ({'fanout': 40}, 0, 1, None, PAPER),
    'stencil 4/8': ({'stencil_span': 4, 'stencil_slope': 8}, 0, 1, None, PAPER),
    'stencil 8/16, narrow': ({'stencil_span': 8, 'stencil_slope': 16}, 0, 1, None, NARROW),
    'dlat 0.025': ({'dlat_deg': 0.025}, 0, 1, None, PAPER),
    'members 8': ({}, 8, 1, None, PAPER),
    'members 8, 8 threads': ({}, 8, 1, 8, PAPER),
    'in time 4': ({}, 0, 4, None, PAPER),
    'in time 4, members 8, 8 threads': ({}, 8, 4, 8, PAPER),
}


def _status_bytes(key: str) -> int:
    with open('/proc/self/status') as f:
        for line in f:
            if line.startswith(key + ':'):
                return int(line.split()[1]) * 1024
    raise RuntimeError(f'no {key} in /proc/self/status')


def _job(settings: dict, n_members: int, n_steps: int, area: dict, route: list):
    from grey_quant import quantify
    from interval_planner import PlannerConfig
    from interval_planner.jobs import prepare
    from interval_planner.wire import PlanRequest
    from wind_ingest import SyntheticJet, synthetic_series

    series = synthetic_series(SyntheticJet(n_members=max(n_members, 3), **area),
                              n_steps=n_steps, step_h=3.0)
    config = PlannerConfig(**settings)
    return prepare(PlanRequest('measured', *route), quantify(series), config,
                   series if n_members else None)


def measure(settings: dict, n_members: int, n_steps: int, place: list) -> dict:
    """In this process: the estimate of one plan and its peak memory above the baseline
    (``_child`` runs it in a fresh process)."""
    from numba import get_num_threads

    from interval_planner.jobs import PlannerCache, plan_prepared
    from interval_planner.scheduler import job_size

    tiny = {'lat_min_deg': 40.0, 'lat_max_deg': 44.0, 'lon_min_deg': -10.0,
            'lon_max_deg': -5.0}
    for steps in (1, 2):  # every kernel and code path loaded: frozen, in time, members
        warm = _job({'fanout': 2, 'dlat_deg': 0.5, 'dlon_deg': 1.0, 'stencil_span': 2}, 2,
                    steps, tiny, ((41.0, -9.0), (43.0, -6.0)))
        plan_prepared(warm, PlannerCache())
    job = _job(settings, n_members, n_steps, *place)
    n_ens = 0 if job.ensemble is None else job.ensemble.n_members
    size = job_size(job.intervals, job.config, n_ens, job.intervals.n_steps)
    try:  # reset the peak resident memory to the current one (Linux >= 4.0)
        with open('/proc/self/clear_refs', 'w') as f:
            f.write('5')
        peak_key = 'VmHWM'
    except OSError:
        peak_key = ''
    import resource

    base = _status_bytes('VmRSS')
    plan_prepared(job, PlannerCache())
    peak = (_status_bytes(peak_key) if peak_key
            else resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024)
    return {'estimate': size.memory_bytes, 'measured': max(peak - base, 0),
            'nodes': size.grid_nodes, 'families': size.link_families,
            'links': size.link_evaluations, 'threads': get_num_threads(),
            'peak_from': peak_key or 'ru_maxrss'}


def _child(name: str) -> dict:
    settings, n_members, n_steps, threads, place = CASES[name]
    env = dict(os.environ)
    if threads is not None:
        env['NUMBA_NUM_THREADS'] = str(threads)
    run = subprocess.run([sys.executable, __file__, '--child',
                          json.dumps([settings, n_members, n_steps, place])],
                         capture_output=True, text=True, timeout=300, env=env)
    assert run.returncode == 0, run.stderr[-3000:]
    return json.loads(run.stdout.strip().splitlines()[-1])


@pytest.fixture(scope='module')
def measured():
    """Every case, measured in processes of their own, two at a time."""
    with ThreadPoolExecutor(2) as pool:
        return dict(zip(CASES, pool.map(_child, CASES), strict=True))


@pytest.mark.parametrize('name', list(CASES))
def test_the_estimate_bounds_the_measured_peak_honestly(measured, name):
    m = measured[name]
    assert m['measured'] > 0, m
    assert m['estimate'] >= m['measured'], m
    assert m['estimate'] <= 4 * m['measured'] + 50 * MB, m


def test_the_settings_that_drive_memory_drive_the_measured_peak(measured):
    """The cases differ where the estimate says they do: a finer grid, member sweeps run
    eight at a time, a large stencil on a narrow grid cost more than the paper's case."""
    paper = measured['paper']
    for name in ('dlat 0.025', 'members 8, 8 threads'):
        assert measured[name]['measured'] > 1.5 * paper['measured'], measured[name]
        assert measured[name]['estimate'] > 1.5 * paper['estimate'], measured[name]
    narrow = measured['stencil 8/16, narrow']
    assert narrow['families'] == 713 and narrow['nodes'] == 801 * 21
    assert narrow['measured'] > 0.8 * paper['measured'], narrow  # 20 times fewer nodes


class _Axes:
    """A wind grid's axes, all :func:`job_size` reads: the paper's area at 1 deg."""

    lat_deg = np.arange(30.0, 70.5, 1.0)
    lon_deg = np.arange(-90.0, 10.5, 1.0)


def _size(n_members=0, n_steps=1, threads=16, **settings):
    from interval_planner import PlannerConfig
    from interval_planner.scheduler import job_size

    return job_size(_Axes, PlannerConfig(**settings), n_members, n_steps, threads)


@pytest.mark.parametrize(('name', 'values'), [
    ('fanout', (10, 20, 40, 80)),
    ('stencil_span', (1, 2, 4, 8)),
    ('stencil_slope', (2, 4, 8, 16)),
    ('dlat_deg', (0.1, 0.05, 0.025)),
])
def test_the_estimate_grows_with_each_grid_setting(name, values):
    base = {'stencil_span': 3} if name == 'stencil_slope' else {}
    sizes = [_size(**{**base, name: v}) for v in values]
    for small, large in pairwise(sizes):
        assert large.memory_bytes > small.memory_bytes, (name, small, large)
        assert large.link_evaluations > small.link_evaluations, (name, small, large)


def test_the_estimate_grows_with_members_and_steps():
    """Member sweeps run as many at once as there are threads: with 16 of them, each
    member from the 5th (fewer weigh less than the Shepard weights being built) to the
    16th is memory too; every member is work. A plan in time keeps a ring of fine winds
    per step and sweep, and interpolates each node at each step it reaches."""
    by_members = [_size(n_members=m) for m in (0, 8, 12, 16)]
    by_steps = [_size(n_members=16, n_steps=s) for s in (2, 4, 8, 16)]
    for sizes in (by_members, by_steps):
        for small, large in pairwise(sizes):
            assert large.memory_bytes > small.memory_bytes, (small, large)
            assert large.link_evaluations > small.link_evaluations, (small, large)
    assert _size(n_members=40).link_evaluations > _size(n_members=16).link_evaluations
    assert _size(n_members=40).memory_bytes == _size(n_members=16).memory_bytes
    assert _size(n_members=16, threads=2).memory_bytes < by_members[-1].memory_bytes


def test_link_families_are_those_of_the_link_geometry():
    from interval_planner import PlannerConfig
    from interval_planner.grid import LinkGeometry
    from interval_planner.scheduler import link_families

    lat = np.arange(30.0, 40.01, 0.1)
    for fanout, span, slope in ((20, 1, 4), (3, 4, 8), (50, 16, 100), (99, 5, 30)):
        config = PlannerConfig(fanout=fanout, stencil_span=span, stencil_slope=slope)
        geometry = LinkGeometry(lat, 0.25, fanout, span=span, slope=slope)
        offsets = link_families(config, lat.size)
        assert np.array_equal(offsets, geometry.offset)
        assert int(np.maximum(lat.size - np.abs(offsets), 0).sum()) == \
            geometry.n_links_per_column


def test_the_paper_case_with_its_members_passes_and_the_attack_is_refused():
    """The default limits pass the paper's case with 34 members (and in time, 4 steps)
    many times over; a peer's stencil of span 16 and slope 100 on it is refused before
    any work, in one line that names the value and the limit."""
    from interval_planner import PlannerConfig
    from interval_planner.scheduler import Limits, size_problem

    limits, paper = Limits(), PlannerConfig()
    for steps in (1, 4):
        size = _size(n_members=34, n_steps=steps)
        assert size.link_evaluations * 15 < limits.max_link_evaluations
        assert size.memory_bytes * 8 < limits.max_job_bytes
        assert size_problem(limits, _Axes, paper, 34, steps, threads=16) is None
    wide = PlannerConfig(stencil_span=16, stencil_slope=100)
    problem = size_problem(limits, _Axes, wide, 34, 1, threads=16)
    assert problem is not None and '\n' not in problem
    assert problem.startswith('estimated 7.91e+10 link evaluations (38 sweeps of 11757 '
                              'link families on 321201 nodes), expected at most 1e+10 '
                              '(max_job_links)'), problem
    fine = PlannerConfig(dlat_deg=0.001)
    problem = size_problem(Limits(max_grid_nodes=10**9), _Axes, fine, 34, 1, threads=16)
    assert problem is not None and problem.startswith('estimated memory ')
    assert problem.endswith('expected at most 2.05e+03 MiB (max_job_mb)'), problem


def table(results: dict) -> str:
    lines = ['| case | nodes | families | link evaluations | estimate [MB] | measured [MB] '
             '| estimate / measured |', '|---|---|---|---|---|---|---|']
    for name, m in results.items():
        lines.append(f"| {name} | {m['nodes']} | {m['families']} | {m['links']:.3g} | "
                     f"{m['estimate'] / MB:.1f} | {m['measured'] / MB:.1f} | "
                     f"{m['estimate'] / max(m['measured'], 1):.2f} |")
    peak_from = {m['peak_from'] for m in results.values()}
    lines.append(f'(numba threads by default: {os.cpu_count()}; peak from '
                 f'{", ".join(sorted(peak_from))})')
    return '\n'.join(lines)

def test_path_families_are_the_links_of_each_step_and_a_foreign_link_is_one_line():
    """LinkGeometry.families: each link of a path, by its (columns, rows) step, the family
    whose span and offset those are; a step the stencil lacks is a ParameterError that
    names it."""
    from interval_planner.errors import ParameterError
    from interval_planner.grid import LinkGeometry

    geometry = LinkGeometry(np.arange(30.0, 40.01, 0.1), 0.25, 6, span=3, slope=4)
    steps, rows = np.array([0, 1, 3, 6, 7]), np.array([10, 4, 9, 10, 12])
    fam = geometry.families(steps, rows)
    assert fam.dtype == np.int64
    assert np.array_equal(geometry.span[fam], np.diff(steps))
    assert np.array_equal(geometry.offset[fam], np.diff(rows))
    assert geometry.families([5], [7]).size == 0
    for steps, rows, pair in (([0, 2], [0, 2], r'\(2, 2\)'),  # gcd(2, 2) > 1: not a family
                              ([0, 1, 1], [0, 0, 0], r'\(0, 0\)'),
                              ([3, 2], [0, 0], r'\(-1, 0\)'),
                              ([0, 4], [0, 1], r'\(4, 1\)'),
                              ([0, 1, 2], [0, 3, 10], r'\(1, 7\)')):
        with pytest.raises(ParameterError, match=pair):
            geometry.families(steps, rows)


if __name__ == '__main__':
    if sys.argv[1:2] == ['--child']:
        print(json.dumps(measure(*json.loads(sys.argv[2]))))
    else:
        with ThreadPoolExecutor(2) as pool:
            print(table(dict(zip(CASES, pool.map(_child, CASES), strict=True))))
