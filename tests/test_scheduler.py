"""The planner node's scheduling rules, without ROS (interval_planner.scheduler)."""

import re
from datetime import UTC, datetime

import pytest

from grey_quant import quantify
from interval_planner import Planner, PlannerConfig
from interval_planner.scheduler import Limits, Scheduler, job_size
from interval_planner.wire import PlanRequest
from tests.conftest import random_ensemble

CONFIG = PlannerConfig(fanout=3, dlat_deg=0.25, dlon_deg=0.5)


def forecast(rng, forecast_id, n_members=3):
    """A one-step forecast: its ensemble and intervals as the node gets them."""
    ens = random_ensemble(rng, n_members=n_members).replace(forecast_id=forecast_id)
    return ens, quantify(ens, 'grey').replace(forecast_id=forecast_id)


def request(request_id, standing=False, members=False):
    return PlanRequest(request_id, (41.0, -10.0), (43.0, -5.0), standing=standing,
                       members=members)


def ids(jobs):
    return [job.request.request_id for job in jobs]


def test_requests_before_intervals_wait_and_are_planned_once(rng):
    s = Scheduler(members_default=False)
    _, iv = forecast(rng, 'f1')
    assert s.on_request(request('a'), 0.0) == []
    assert s.on_request(request('s', standing=True), 0.0) == []
    assert [n.level for n in s.take_notes()] == ['warn', 'warn']
    jobs = s.on_intervals(iv, 1.0)
    assert ids(jobs) == ['s', 'a']  # standing first, then those that waited, in order
    assert all(job.intervals is iv and job.ensemble is None for job in jobs)
    _, iv2 = forecast(rng, 'f2')
    assert ids(s.on_intervals(iv2, 2.0)) == ['s']  # the one-off is not planned again
    assert ids(s.on_request(request('b'), 3.0)) == ['b']


def test_intervals_wait_for_their_ensemble_then_plan_with_members(rng):
    s = Scheduler(members_default=True, members_wait_s=3.0)
    ens, iv = forecast(rng, 'f1')
    s.on_request(request('s', standing=True, members=True), 0.0)
    assert s.on_intervals(iv, 10.0) == []
    assert s.wait_deadline == 13.0
    assert s.on_request(request('late'), 11.0) == []  # waits with the intervals
    jobs = s.on_ensemble(ens, 12.0)
    assert ids(jobs) == ['s', 'late']
    assert jobs[0].ensemble is ens and jobs[1].ensemble is None  # 'late' asked no members
    assert s.wait_deadline is None


def test_an_ensemble_that_comes_too_late_is_planned_again(rng):
    s = Scheduler(members_default=True, members_wait_s=3.0)
    ens, iv = forecast(rng, 'f1')
    s.on_request(request('s', standing=True, members=True), 0.0)
    s.on_request(request('plain', standing=True, members=False), 0.0)
    s.on_intervals(iv, 10.0)
    assert s.on_tick(12.9) == []
    jobs = s.on_tick(13.0)
    assert ids(jobs) == ['s', 'plain'] and all(j.ensemble is None for j in jobs)
    assert any('no ensemble for f1' in n.message for n in s.take_notes())
    for job in jobs:
        s.planned(job)
    again = s.on_ensemble(ens, 20.0)
    assert ids(again) == ['s'] and again[0].ensemble is ens  # only those wanting members
    s.planned(again[0])
    assert s.on_ensemble(ens, 21.0) == []  # already planned with members


def test_an_ensemble_of_another_forecast_is_not_used(rng):
    s = Scheduler(members_default=True, members_wait_s=3.0)
    ens_old, _ = forecast(rng, 'old')
    _, iv = forecast(rng, 'new')
    s.on_request(request('s', standing=True, members=True), 0.0)
    s.on_intervals(iv, 0.0)
    assert s.on_ensemble(ens_old, 1.0) == []
    assert s.wait_deadline == 3.0


def test_standing_requests_are_capped_oldest_first(rng):
    s = Scheduler(members_default=False, limits=Limits(max_standing=2))
    for name in ('a', 'b', 'c'):
        s.on_request(request(name, standing=True), 0.0)
    s.on_request(request('a', standing=True), 0.0)  # a again: 'b' is now the oldest
    assert list(s.standing) == ['c', 'a']
    assert sum('dropped' in n.message for n in s.take_notes()) == 2


def test_waiting_one_offs_are_capped_and_the_refused_one_is_named(rng):
    s = Scheduler(members_default=False, limits=Limits(max_pending=2))
    for name in ('a', 'b', 'c'):
        s.on_request(request(name), 0.0)
    refused = [n for n in s.take_notes() if n.refused is not None]
    assert [n.refused.request_id for n in refused] == ['c']
    assert 'max_pending' in refused[0].message
    _, iv = forecast(rng, 'f1')
    assert ids(s.on_intervals(iv, 1.0)) == ['a', 'b']


def test_inputs_over_the_limits_are_refused_before_any_work(rng):
    s = Scheduler(members_default=False, limits=Limits(max_members=4, max_wind_nodes=20))
    ens, iv = forecast(rng, 'f1', n_members=5)
    assert s.on_ensemble(ens, 0.0) == []
    assert s.ensemble is None
    note, = s.take_notes()
    assert note.level == 'error' and '5 members, expected at most 4' in note.message
    # 5 x 6 = 30 wind nodes > 20: refused, and the planner keeps what it had.
    assert s.on_intervals(iv, 0.0) == []
    assert s.intervals is None
    assert '30 wind-grid nodes, expected at most 20' in s.take_notes()[0].message


@pytest.mark.parametrize(('limits', 'match'), [
    (Limits(max_grid_nodes=100), r'planning grid of 187 nodes, expected at most 100'),
    # 187 nodes: (13 x 7 x 17 + 176 x 187) x 17/16 + 4 MiB = 4230916 bytes
    (Limits(max_job_bytes=10_000), r'estimated memory 4.03 MiB, expected at most 0.00954 MiB'),
    # 4 sweeps x 11 columns x (7 x 17 - 2 x (1 + 2 + 3)) links into a column = 4708
    (Limits(max_link_evaluations=1000), r'estimated 4.71e\+03 link evaluations \(4 sweeps of 7 '
     r'link families on 187 nodes\), expected at most 1e\+03 \(max_job_links\)$'),
], ids=['grid', 'memory', 'links'])
def test_jobs_over_the_limits_are_named(rng, limits, match):
    s = Scheduler(members_default=False, limits=limits)
    _, iv = forecast(rng, 'f1')
    job, = s.on_intervals(iv, 0.0) + s.on_request(request('a'), 0.0)
    problem = s.check(job, CONFIG)
    assert problem is not None and re.search(match, problem), problem
    assert '\n' not in problem


def test_job_size_is_the_documented_formula(rng):
    """Hand-counted (187 nodes: 17 rows x 11 columns, 7 link families, 5 x 6 wind nodes):
    frozen, the Shepard weights being built are the peak; in time with 6 steps, the four
    time sweeps (weights twice, cost and predecessors, each sweep's ring of fine winds,
    the coarse stack of 7 fields per step)."""
    _, iv = forecast(rng, 'f1')
    one, six = job_size(iv, CONFIG, threads=2), job_size(iv, CONFIG, n_steps=6, threads=2)
    kept = 13 * 7 * 17
    frozen = kept + max(120 * 7 * 17, 176 * 187, (32 + 4 * 16) * 187 + (7 * 8 + 16) * 187)
    assert one.memory_bytes == frozen + frozen // 16 + 4 * 2**20
    ring = 2 * (16 * 7 + 40) + 20
    in_time = kept + (32 + 32 + 4 * 16) * 187 + 4 * 17 * ring + (8 * 7 * 6 + 16) * 30
    assert six.memory_bytes == in_time + in_time // 16 + 4 * 2**20
    assert (one.link_families, one.link_evaluations) == (7, 4 * 11 * 107)
    assert six.link_evaluations == 4 * 11 * 107 + 4 * 187 * 6


def test_an_ensemble_of_other_valid_times_is_not_used(rng):
    """Same forecast id, other steps (an ingest restricted to one valid time, say): the
    intervals are planned without members rather than on mismatched members."""
    s = Scheduler(members_default=True, members_wait_s=3.0)
    ens, iv = forecast(rng, 'f1')
    six_utc = datetime(2016, 1, 9, 6, tzinfo=UTC)
    later = ens.step(0).replace(valid_times=(six_utc,))
    s.on_request(request('a', standing=True, members=True), 0.0)
    assert s.on_intervals(iv, 0.0) == []
    assert s.on_ensemble(later, 1.0) == []
    assert not s.ensemble_matches()
    assert s.on_tick(3.5)[0].ensemble is None


def test_job_size_matches_the_planner_it_predicts(rng):
    """The estimate is computed from the axes and settings alone; the planner built for
    them agrees: its grid, its link families, the links into one column."""
    for dlat, dlon, span, slope in ((0.25, 0.5, 1, 4), (0.1, 0.25, 3, 2), (0.3, 0.7, 2, 9),
                                    (0.05, 0.5, 4, 30)):
        config = PlannerConfig(fanout=2, dlat_deg=dlat, dlon_deg=dlon, stencil_span=span,
                               stencil_slope=slope)
        _, iv = forecast(rng, 'f')
        planner = Planner(iv.lat_deg, iv.lon_deg, config)
        size = job_size(iv, config)
        n_rows, n_cols = planner.grid.shape
        assert size.grid_nodes == n_rows * n_cols
        assert size.sweeps == 4
        assert size.link_families == planner.geometry.span.size
        assert size.link_evaluations == 4 * n_cols * planner.geometry.n_links_per_column


@pytest.mark.parametrize('field', ['max_members', 'max_grid_nodes', 'max_link_evaluations',
                                   'max_pending'])
@pytest.mark.parametrize('value', [0, -1, 2.5, True])
def test_bad_limits_are_refused(field, value):
    with pytest.raises(ValueError, match=f'{field}={value!r}, expected an integer >= 1'):
        Limits(**{field: value})
