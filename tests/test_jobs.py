"""One request on one forecast (interval_planner.jobs): the rule of time, the cut to the
route, the limits; what the planner node runs locally and on Dask."""

from datetime import UTC, datetime, timedelta

import numpy as np
import pytest

from grey_quant import quantify
from interval_planner import PlannerConfig, plan
from interval_planner.errors import ParameterError, PlannerError
from interval_planner.jobs import PlannerCache, departure_of, plan_request
from interval_planner.scheduler import Limits
from interval_planner.timed import plan_in_time
from interval_planner.wire import PlanRequest
from wind_ingest import SyntheticJet, WindEnsemble, synthetic_series

CONFIG = PlannerConfig(dlat_deg=0.5, dlon_deg=1.0, fanout=4)
ROUTE = ((40.0, -60.0), (55.0, -10.0))
T0 = datetime(2016, 1, 9, tzinfo=UTC)


@pytest.fixture(scope='module')
def forecast():
    series = synthetic_series(SyntheticJet(n_members=3), n_steps=4, step_h=3.0)
    return series, quantify(series)


def test_one_valid_time_is_the_frozen_plan_and_records_the_departure(forecast):
    series, _ = forecast
    step = series.step(0)
    one = quantify(step)
    departure = T0 + timedelta(hours=5)  # not checked on a frozen wind: recorded
    result = plan_request(PlanRequest('a', *ROUTE, departure_time=departure), one, CONFIG)
    ref = plan(quantify(step), *ROUTE, CONFIG)
    assert result.lower.time_s == ref.lower.time_s and result.upper.time_s == ref.upper.time_s
    assert result.settings['time_model'] == 'frozen'
    assert result.settings['departure_time'] == departure.isoformat()


def test_several_valid_times_plan_in_time_from_the_departure_rule(forecast):
    series, intervals = forecast
    for request, default, expected in [
            (PlanRequest('first', *ROUTE), None, T0),
            (PlanRequest('default', *ROUTE), T0 + timedelta(hours=4), T0 + timedelta(hours=4)),
            (PlanRequest('own', *ROUTE, departure_time=T0 + timedelta(hours=1)),
             T0 + timedelta(hours=4), T0 + timedelta(hours=1))]:
        result = plan_request(request, intervals, CONFIG, default_departure=default)
        ref = plan_in_time(intervals, expected, *ROUTE, CONFIG)
        assert result.settings['time_model'] == 'in_time'
        assert result.settings['departure_time'] == expected.isoformat()
        assert result.lower.time_s == pytest.approx(ref.lower.time_s, rel=1e-12)
        assert result.upper.time_s == pytest.approx(ref.upper.time_s, rel=1e-12)


@pytest.mark.parametrize('hours', [-0.5, 9.25, 24 * 365 * 100])
def test_a_departure_outside_the_forecast_is_refused_with_its_range(forecast, hours):
    _, intervals = forecast
    request = PlanRequest('x', *ROUTE, departure_time=T0 + timedelta(hours=hours))
    with pytest.raises(ParameterError, match=r'outside the forecast synthetic-jet-2016-3-4x3h, '
                       r'which covers 2016-01-09T00:00Z \.\. 2016-01-09T09:00Z'):
        plan_request(request, intervals, CONFIG)
    assert departure_of(PlanRequest('y', *ROUTE), intervals) == T0


def test_members_in_time_need_the_same_valid_times(forecast):
    series, intervals = forecast
    result = plan_request(PlanRequest('m', *ROUTE), intervals, CONFIG, ensemble=series)
    assert result.members is not None and len(result.members) == 3
    other = WindEnsemble.concat(series.steps[:3])
    with pytest.raises(ParameterError, match='has valid times'):
        plan_request(PlanRequest('m', *ROUTE), intervals, CONFIG, ensemble=other)


def test_limits_are_checked_on_the_cut_grid_before_planning(forecast):
    _, intervals = forecast
    with pytest.raises(PlannerError, match=r'refused before planning: estimated memory'):
        plan_request(PlanRequest('big', *ROUTE), intervals, CONFIG,
                     limits=Limits(max_job_bytes=10_000))


def test_a_global_series_is_cut_to_the_route_and_plans_as_the_regional_one():
    """The same analytic winds on a global 0..359 grid and on a regional one: the global
    one is cut to the route window (the shorter way, across 0 deg), and both plan alike; the
    origin's longitude as -60 or 300 makes no difference."""
    def series_on(lon):
        lat = np.arange(20.0, 71.0)
        steps = []
        for k in range(3):
            lat2, lon2 = np.meshgrid(lat, lon, indexing='ij')
            east = (20.0 + 5 * k) * np.cos(np.radians(lat2)) + 0.0 * lon2
            north = 2.0 * np.sin(np.radians(lon2))
            ens = synthetic_series(SyntheticJet(n_members=2), 1).replace(
                lat_deg=lat, lon_deg=lon, east_mps=np.stack([east, east + 1.0])[None],
                north_mps=np.stack([north, north - 1.0])[None],
                valid_times=(T0 + timedelta(hours=3 * k),), forecast_id='g')
            steps.append(ens)
        return quantify(WindEnsemble.concat(steps))

    global_iv = series_on(np.arange(0.0, 360.0))
    regional = series_on(np.arange(-80.0, 21.0))
    route_west = ((40.0, -60.0), (55.0, 10.0))
    route_east = ((40.0, 300.0), (55.0, 10.0))
    cache = PlannerCache()
    a = plan_request(PlanRequest('g', *route_west), global_iv, CONFIG, planners=cache)
    b = plan_request(PlanRequest('g', *route_east), global_iv, CONFIG, planners=cache)
    c = plan_request(PlanRequest('r', *route_west), regional, CONFIG)
    assert a.settings['window_deg'] is not None
    assert a.lower.time_s == b.lower.time_s
    assert a.lower.time_s == pytest.approx(c.lower.time_s, rel=1e-9)
    assert a.upper.time_s == pytest.approx(c.upper.time_s, rel=1e-9)


def test_a_job_that_fails_inside_is_answered_not_raised(forecast, monkeypatch):
    """Whatever a job raises becomes its answer (the node's worker, a Dask task and the
    loop over standing requests all go on)."""
    from interval_planner import executor

    def broken(*args, **kwargs):
        raise ZeroDivisionError('on purpose')

    monkeypatch.setattr(executor, 'plan_request', broken)
    _, intervals = forecast
    outcome = executor.run_job(PlanRequest('z', *ROUTE), intervals, None, CONFIG, None, None)
    assert outcome.result is None
    assert outcome.error == 'internal error: ZeroDivisionError: on purpose'


@pytest.mark.parametrize('text', ['9999-12-31T23:59:59-23:59', '0001-01-01T00:00:00+23:59'])
def test_departures_beyond_what_utc_holds_are_refused(text):
    from interval_planner.wire import parse_departure

    with pytest.raises(ParameterError, match='is out of range, expected a time between'):
        parse_departure(text)
    assert parse_departure('2016-01-09T03:00+02:00') == datetime(2016, 1, 9, 1, tzinfo=UTC)


def test_valid_times_without_an_offset_are_read_as_utc():
    from msgs_json import MessageError, time_from_json

    assert time_from_json('2016-01-09T00:00:00') == T0
    with pytest.raises(MessageError, match='out of range in UTC'):
        time_from_json('9999-12-31T23:59:59-23:59')
