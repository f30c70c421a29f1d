"""The ingest node on a watched directory (issue 24, item 2): the pipeline starts on an empty
directory, a run written into it is published and a standing request is planned on it, a newer
run replans it, a partial run and a corrupt file are one line each and the last good forecast
stays; run-time directories are limited to data_dir."""

from __future__ import annotations

import pytest
from rclpy.exceptions import ParameterException
from rclpy.parameter import Parameter
from std_msgs.msg import String

from grey_quant.node import GreyQuantNode
from interval_planner.node import IntervalPlannerNode
from interval_planner.wire import PlanRequest, request_to_doc
from msgs_json import decode, encode
from ros_common.ros import LATCHED_QOS, REQUEST_QOS, RESULT_QOS
from tests.test_watch import RUN_A, RUN_B, grib_run
from wind_ingest.node import WindIngestNode

#: A coarse planning grid inside the test files' area (25.5..75 N, 60 W..60 E).
GRID = [Parameter('dlat_deg', value=1.0), Parameter('dlon_deg', value=2.0),
        Parameter('fanout', value=3), Parameter('tas_kt', value=450.0)]
ROUTE = ((45.0, -30.0), (55.0, 0.0))
STEPS_H = (12, 18)
DEADLINE_S = 120.0  # generous: each read is a child process, each plan a real DP


def watched_ingest(ros, directory, **more):
    params = {'source': 'directory', 'directory': str(directory), 'pattern': '*.grib',
              'settle_s': 0.5, 'expect_steps': len(STEPS_H), 'poll_period_s': 0.2,
              'level_hpa': 250.0, 'area': '35,65,-45,15', **more}
    return ros.add(WindIngestNode(context=ros.context, parameter_overrides=[
        Parameter(k, value=v) for k, v in params.items()]))


def said(ros, text: str) -> list[str]:
    return [s.message for s in ros.diagnostics if s.name == 'wind_ingest' and text in s.message]


def test_each_new_run_in_the_directory_is_published_and_replanned(ros, tmp_path):
    incoming = tmp_path / 'incoming'
    incoming.mkdir()
    watched_ingest(ros, incoming)
    ros.add(GreyQuantNode(context=ros.context))
    ros.add(IntervalPlannerNode(context=ros.context, parameter_overrides=[
        *GRID, Parameter('plan_default', value=False), Parameter('members', value=False)]))
    ensembles = ros.listen('/wind/ensemble', LATCHED_QOS)
    results = ros.listen('/plan/result', RESULT_QOS)
    assert ros.spin_until(lambda: said(ros, "no file matches '*.grib'"), DEADLINE_S)
    ros.publisher('/plan/request', REQUEST_QOS).publish(String(data=encode(request_to_doc(
        PlanRequest('watch', *ROUTE, standing=True)))))
    assert ensembles == [] and results == []  # nothing to publish, nothing planned yet

    def planned_on(run):
        stamp = f'{run:%Y%m%dT%H}'
        return [d for d in (decode(m.data) for m in results)
                if d['request_id'] == 'watch' and d['status'] == 'ok'
                and stamp in d['forecast_id']]

    grib_run(incoming / 'a.grib', RUN_A, steps_h=STEPS_H, age_s=None)  # arrives now
    assert ros.spin_until(lambda: planned_on(RUN_A), DEADLINE_S), said(ros, '')
    first = decode(ensembles[-1].data)
    assert len(first['valid_times']) == 2 and first['valid_times'][0].startswith('2026-12-20T12')

    grib_run(incoming / 'b.grib', RUN_B, steps_h=STEPS_H, add_mps=25.0, age_s=None)
    assert ros.spin_until(lambda: planned_on(RUN_B), DEADLINE_S), said(ros, '')
    published = len(ensembles)
    assert 'b.grib' in decode(ensembles[-1].data)['source']
    a_result, b_result = planned_on(RUN_A)[-1], planned_on(RUN_B)[-1]
    assert a_result['forecast_id'] != b_result['forecast_id']
    # 25 m/s more westerly wind on run B: the eastbound route is faster on it.
    assert b_result['upper']['time_s'] < 0.97 * a_result['lower']['time_s']

    # A partial run (one of two steps) and a late older run: a line each, nothing published.
    grib_run(incoming / 'c.grib', RUN_B.replace(hour=12), steps_h=(12,), age_s=None)
    assert ros.spin_until(lambda: said(ros, 'steps missing; not published'), DEADLINE_S)
    (incoming / 'c.grib').unlink()
    grib_run(incoming / 'old.grib', RUN_A.replace(hour=0, day=19), steps_h=STEPS_H)
    assert ros.spin_until(lambda: said(ros, 'ignored: older than the published run '
                                             '2026-12-20 06:00 UTC'), DEADLINE_S)
    # A corrupt file: one line naming it.
    (incoming / 'd.grib').write_bytes(b'GRIB' + b'\0' * 100)
    assert ros.spin_until(lambda: said(ros, f'{incoming / "d.grib"}: '), DEADLINE_S)
    assert len(ensembles) == published  # the last good forecast (latched) stays


def test_a_run_time_directory_must_be_the_start_one_or_inside_data_dir(ros, tmp_path):
    start, allowed, other = tmp_path / 'start', tmp_path / 'data' / 'in', tmp_path / 'other'
    for d in (start, allowed, other):
        d.mkdir(parents=True)
    node = watched_ingest(ros, start, data_dir=str(tmp_path / 'data'))
    refused = node.set_parameters([Parameter('directory', value=str(other))])[0]
    assert not refused.successful
    assert refused.reason == (f"directory {str(other)!r} refused: it is outside data_dir "
                              f"{str(tmp_path / 'data')!r} (after resolving '..' and symbolic "
                              "links)")
    assert node.set_parameters([Parameter('directory', value=str(allowed))])[0].successful
    assert node.set_parameters([Parameter('directory', value=str(start))])[0].successful


def test_a_bad_watch_parameter_is_one_line(ros, tmp_path):
    with pytest.raises(ParameterException, match='completion'):
        watched_ingest(ros, tmp_path, completion='size')
    node = watched_ingest(ros, tmp_path / 'missing')
    assert ros.spin_until(lambda: said(ros, f"cannot watch the directory: directory "
                                            f"'{tmp_path / 'missing'}' does not exist"), 30.0)
    assert node is not None


def test_a_run_present_at_start_is_published_and_again_on_a_parameter_change(ros, tmp_path):
    grib_run(tmp_path / 'a.grib', RUN_A, steps_h=STEPS_H)  # written an hour ago
    node = watched_ingest(ros, tmp_path)
    ensembles = ros.listen('/wind/ensemble', LATCHED_QOS)
    assert ros.spin_until(lambda: ensembles, DEADLINE_S)
    first = decode(ensembles[-1].data)
    # The nodes enclosing 35..65 N, 45 W..15 E on the grid 25.5 + 0.75 i N, -60 + 0.75 j E:
    # 34.5..65.25 N (42 rows), 45 W..15 E (81 columns); then 39.75..50.25 N, 30..15 W.
    assert (len(first['lat_deg']), len(first['lon_deg'])) == (42, 81)
    assert node.set_parameters([Parameter('area', value='40,50,-30,-15')])[0].successful
    assert ros.spin_until(lambda: len(ensembles) == 2, DEADLINE_S)
    second = decode(ensembles[-1].data)
    assert (len(second['lat_deg']), len(second['lon_deg'])) == (15, 21)
    assert second['forecast_id'] == first['forecast_id']
