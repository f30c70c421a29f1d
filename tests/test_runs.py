"""Any series of valid times (issue 24, item 1): analyses (each valid time its own run at
step 0, as ERA5), forecasts, files of several runs; the ``runs`` rule for a valid time of
several runs; each step's run and step carried to the documents and the result."""

import json
from datetime import UTC, datetime
from pathlib import Path

import eccodes
import netCDF4
import numpy as np
import pytest
from rclpy.parameter import Parameter

from grey_quant import quantify
from grey_quant.wire import doc_to_intervals, intervals_to_doc
from interval_planner.cli import main as planner_main
from interval_planner.outputs.figures import _forecast_line
from interval_planner.wire import forecast_info
from msgs_json import MessageError, decode, encode
from ros_common.ros import LATCHED_QOS
from wind_ingest import ForecastFileError, load_forecast, write_netcdf
from wind_ingest.backends import inspect
from wind_ingest.ensemble import WindEnsemble
from wind_ingest.node import WindIngestNode
from wind_ingest.runs import LISTED_RUNS, RUNS, check_run_steps, choose_runs, runs_lines
from wind_ingest.wire import doc_to_ensemble, ensemble_to_doc

DATA = Path(__file__).parent / 'data'
#: One run (2011-12-15 12 UTC), u/v at 250 hPa, steps 12, 18, 24, 30 h (valid 16th 00..18).
UV4 = DATA / 'ecmwf_oper_uv250_20111215T12_4steps.grib'
#: Ten members of z 500 hPa, one run (2012-09-20 00 UTC), steps 96..114 h.
ENS4 = DATA / 'ecmwf_ens10_z500_20120920T00_4steps.grib'
RUN = datetime(2011, 12, 15, 12, tzinfo=UTC)
VALID = tuple(datetime(2011, 12, 16, h, tzinfo=UTC) for h in (0, 6, 12))
ISO = {t: t.isoformat() for t in (RUN, *VALID)}
ROUTE = ['--level', '250', '--origin', '45,-50', '--destination', '60,40', '--dlat', '1',
         '--dlon', '1', '--fanout', '3']


def rewrite(path, out, keep=lambda h: True, analysis=lambda h: False, scale_u=1.0):
    """Write the messages of ``path`` that ``keep`` keeps to ``out``; those ``analysis``
    names become analyses (run = their valid time, step 0), optionally with u scaled.
    Returns ``{(valid, shortName, number): values}`` of what was written (as decoded)."""
    written, values = [], {}
    with open(path, 'rb') as f:
        while (h := eccodes.codes_grib_new_from_file(f)) is not None:
            try:
                if not keep(h):
                    continue
                if analysis(h):
                    date, time = (eccodes.codes_get(h, 'validityDate'),
                                  eccodes.codes_get(h, 'validityTime'))
                    eccodes.codes_set(h, 'dataDate', date)
                    eccodes.codes_set(h, 'dataTime', time)
                    eccodes.codes_set(h, 'step', 0)
                    if scale_u != 1.0 and eccodes.codes_get(h, 'shortName') == 'u':
                        field = eccodes.codes_get_double_array(h, 'values')
                        eccodes.codes_set_double_array(h, 'values', field * scale_u)
                message = eccodes.codes_get_message(h)
            finally:
                eccodes.codes_release(h)
            check = eccodes.codes_new_from_message(message)
            when = datetime.strptime(f"{eccodes.codes_get(check, 'validityDate')}"
                                     f"{eccodes.codes_get(check, 'validityTime'):04d}",
                                     '%Y%m%d%H%M').replace(tzinfo=UTC)
            values[(when, eccodes.codes_get(check, 'shortName'),
                    eccodes.codes_get(check, 'number'))] = \
                eccodes.codes_get_double_array(check, 'values')
            eccodes.codes_release(check)
            written.append(message)
    Path(out).write_bytes(b''.join(written))
    return values


def first_three(h):
    return eccodes.codes_get(h, 'step') in (12, 18, 24)


@pytest.fixture(scope='module')
def files(tmp_path_factory):
    """The same winds as one forecast's 3 steps and as 3 analyses; and a file mixing the
    forecast with an analysis of its second valid time (u halved there)."""
    d = tmp_path_factory.mktemp('runs')
    out = {'forecast': d / 'forecast3.grib', 'analyses': d / 'analyses3.grib',
           'mixed': d / 'mixed.grib'}
    rewrite(UV4, out['forecast'], first_three)
    rewrite(UV4, out['analyses'], first_three, analysis=lambda h: True)
    forecast = out['forecast'].read_bytes()
    extra = d / 'analysis06.grib'
    out['values06'] = rewrite(UV4, extra, lambda h: eccodes.codes_get(h, 'step') == 18,
                              analysis=lambda h: True, scale_u=0.5)
    out['mixed'].write_bytes(forecast + extra.read_bytes())
    return out


def test_a_reanalysis_reads_as_the_same_series_with_its_own_runs(files):
    fc, an = load_forecast(files['forecast'], 250), load_forecast(files['analyses'], 250)
    assert fc.valid_times == an.valid_times == VALID
    for name in ('east_mps', 'north_mps', 'lat_deg', 'lon_deg'):
        np.testing.assert_array_equal(getattr(fc, name), getattr(an, name))
    assert fc.provenance == tuple({'run': ISO[RUN], 'step': s} for s in ('12', '18', '24'))
    assert an.provenance == tuple({'run': ISO[t], 'step': '0'} for t in VALID)
    assert an.forecast_id == 'analyses3.grib:20111216T00+0h..20111216T12+0h:250hPa'
    assert fc.forecast_id == 'forecast3.grib:20111215T12+12h:250hPa'  # as before
    split = []  # one file per analysis, given latest first
    for step in (24, 18, 12):
        split.append(files['analyses'].with_name(f'analysis_{step}.grib'))
        rewrite(UV4, split[-1], lambda h, s=step: eccodes.codes_get(h, 'step') == s,
                analysis=lambda h: True)
    many = load_forecast(split, 250)
    assert many.valid_times == VALID and many.provenance == an.provenance
    np.testing.assert_array_equal(many.east_mps, an.east_mps)
    for k, when in enumerate(VALID):  # --valid-time picks each time
        one = load_forecast(files['analyses'], 250, valid_time=when)
        assert one.valid_times == (when,) and one.provenance == (an.provenance[k],)
        np.testing.assert_array_equal(one.east_mps, fc.east_mps[k:k + 1])


def plan_file(path, tmp_path, *args):
    out = tmp_path / f'{Path(path).stem}{len(args)}.json'
    assert planner_main(['plan', '--input', str(path), *ROUTE, *args, '-o', str(out),
                         '--quiet']) == 0
    return json.loads(out.read_text())


def test_a_reanalysis_plans_in_time_exactly_as_the_forecast_of_the_same_winds(files, tmp_path):
    fc = plan_file(files['forecast'], tmp_path, '--departure', '2011-12-16T01:00Z')
    an = plan_file(files['analyses'], tmp_path, '--departure', '2011-12-16T01:00Z')
    for name in ('lower', 'upper', 'mean', 'no_wind'):
        assert an[name] == fc[name]  # paths, times and waypoint times, to the bit
    assert an['forecast']['valid_times'] == fc['forecast']['valid_times']
    assert fc['forecast']['provenance'] == [
        {'valid_time': ISO[t], 'run': ISO[RUN], 'step': s}
        for t, s in zip(VALID, ('12', '18', '24'), strict=True)]
    assert an['forecast']['provenance'] == [
        {'valid_time': ISO[t], 'run': ISO[t], 'step': '0'} for t in VALID]
    assert 'run 2011-12-15 12:00 UTC' in _forecast_line(fc)
    assert '3 runs 2011-12-16 00:00 UTC .. 2011-12-16 12:00 UTC' in _forecast_line(an)
    # The report lists each step with its run.
    result = tmp_path / 'analyses.json'
    result.write_text(json.dumps(an))
    assert planner_main(['report', str(result), '-o', str(tmp_path / 'rep'), '--input',
                         str(files['analyses']), '--level', '250', '--quiet']) == 0
    report = (tmp_path / 'rep' / 'report.md').read_text()
    table = report[report.index('| valid | run | step |'):].splitlines()[2:5]
    assert table == [f'| {ISO[t]} | {ISO[t]} | 0 h |' for t in VALID]
    one = plan_file(files['analyses'], tmp_path, '--valid-time', '2011-12-16T06:00Z')
    assert one['forecast']['provenance'] == [
        {'valid_time': ISO[VALID[1]], 'run': ISO[VALID[1]], 'step': '0'}]
    assert one['forecast']['valid_times'] == [ISO[VALID[1]]]


def test_inspect_lists_each_run_and_its_steps(files):
    an = inspect(files['analyses'])
    assert an[0] == (f"{files['analyses']}: GRIB, 6 fields, 3 runs (2011-12-16 00:00 .. "
                     '2011-12-16 12:00 UTC), 3 valid times')
    assert an[1:4] == [f'  run 2011-12-16 {h}:00 UTC: step 0 h, valid 2011-12-16 {h}:00'
                       for h in ('00', '06', '12')]
    fc = inspect(files['forecast'])
    assert fc[0] == (f"{files['forecast']}: GRIB, 6 fields, run 2011-12-15 12:00 UTC, steps "
                     '12, 18, 24 h (3 valid times)')
    mixed = inspect(files['mixed'])
    assert mixed[1:3] == [
        '  run 2011-12-15 12:00 UTC: steps 12, 18, 24 h (3 valid times), valid 2011-12-16 '
        '00:00 .. 2011-12-16 12:00',
        '  run 2011-12-16 06:00 UTC: step 0 h, valid 2011-12-16 06:00']
    assert mixed[3] == ('  valid 2011-12-16 06:00 from 2 runs (2011-12-15T12:00Z +18 h, '
                        '2011-12-16T06:00Z +0 h): read with --runs latest (the latest run), '
                        'or give one run')


REFUSAL = ('valid time 2011-12-16T06:00Z comes from 2 runs (2011-12-15T12:00Z +18 h, '
           '2011-12-16T06:00Z +0 h): give one run per valid time, or --runs latest '
           '(runs:=latest) to keep the latest')


def test_a_valid_time_of_two_runs_is_refused_or_read_from_the_latest(files):
    mixed = files['mixed']
    with pytest.raises(ForecastFileError) as err:
        load_forecast(mixed, 250)
    assert str(err.value) == f'{mixed}: {REFUSAL}'
    with pytest.raises(ForecastFileError, match='comes from 2 runs'):
        load_forecast(mixed, 250, valid_time=VALID[1])
    # A valid time of one run is picked from the mixed file as from any other.
    first = load_forecast(mixed, 250, valid_time=VALID[0])
    assert first.provenance == ({'run': ISO[RUN], 'step': '12'},)
    latest = load_forecast(mixed, 250, runs='latest')
    assert latest.valid_times == VALID
    assert latest.provenance == ({'run': ISO[RUN], 'step': '12'},
                                 {'run': ISO[VALID[1]], 'step': '0'},
                                 {'run': ISO[RUN], 'step': '24'})
    fc = load_forecast(files['forecast'], 250)
    # Step 1 is the analysis: its u as written (halved; the file's rows run north to south).
    u06 = files['values06'][(VALID[1], 'u', 0)].reshape(67, 161)[::-1]
    np.testing.assert_array_equal(latest.east_mps[1, 0], u06)
    np.testing.assert_allclose(latest.east_mps[1], 0.5 * fc.east_mps[1], atol=0.02)
    for k in (0, 2):  # the others: the forecast's
        np.testing.assert_array_equal(latest.east_mps[k], fc.east_mps[k])
    with pytest.raises(ForecastFileError) as err:
        load_forecast(mixed, 250, runs='newest')
    assert str(err.value) == f"{mixed}: runs='newest', expected one of one, latest"
    assert RUNS == ('one', 'latest')


def test_the_command_line_refuses_mixed_runs_in_one_line_and_takes_latest(files, tmp_path,
                                                                         capsys):
    out = tmp_path / 'r.json'
    code = planner_main(['plan', '--input', str(files['mixed']), *ROUTE, '-o', str(out), '-q'])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and REFUSAL in err[0]
    doc = plan_file(files['mixed'], tmp_path, '--runs', 'latest', '--departure',
                    '2011-12-16T01:00Z')
    assert [p['run'] for p in doc['forecast']['provenance']] == [ISO[RUN], ISO[VALID[1]],
                                                                 ISO[RUN]]


def test_the_fleet_reads_mixed_runs_by_the_same_rule(files, tmp_path, capsys):
    flights = tmp_path / 'flights.csv'
    flights.write_text('flight_id,origin,destination,tas_kt,departure\n'
                       'F1,"45,-50","60,40",400,2011-12-16T01:00Z\n')
    args = ['fleet', '--input', str(files['mixed']), '--level', '250', '--dlat', '1', '--dlon',
            '1', '--fanout', '3', '--flights', str(flights), '-o', str(tmp_path / 'f.jsonl'),
            '--quiet']
    assert planner_main(args) == 2
    assert REFUSAL in capsys.readouterr().err
    assert planner_main([*args, '--runs', 'latest']) == 0
    doc = json.loads((tmp_path / 'f.jsonl').read_text().splitlines()[0])
    assert doc['status'] == 'ok', doc
    assert [p['run'] for p in doc['forecast']['provenance']] == [ISO[RUN], ISO[VALID[1]],
                                                                 ISO[RUN]]


def test_a_run_with_a_missing_step_or_member_is_refused_in_one_line(tmp_path):
    hole = tmp_path / 'hole.grib'  # steps 12, 24, 30: 18 is missing
    rewrite(UV4, hole, lambda h: eccodes.codes_get(h, 'step') != 18)
    with pytest.raises(ForecastFileError) as err:
        load_forecast(hole, 250)
    assert str(err.value) == (f'{hole}: run 2011-12-15T12:00Z has steps 12, 24, 30 h: a step '
                              'is missing between 12 and 24 h (its steps are 6 h apart after)')
    # A step of it may still be picked.
    assert load_forecast(hole, 250, valid_time='2011-12-16T18:00Z').n_steps == 1
    # Lead times that grow coarser are no hole (a forecast's 1 h, then 3 h steps).
    run = datetime(2016, 1, 9, tzinfo=UTC)
    check_run_steps({run: [run.replace(hour=h) for h in (0, 1, 2, 3, 6, 9)]}, 'x')
    # Analyses of ten members, one member missing at one time: one line naming the runs.
    gap = tmp_path / 'gap_analyses.grib'
    rewrite(ENS4, gap, lambda h: (eccodes.codes_get(h, 'step'),
                                  eccodes.codes_get(h, 'number')) != (108, 3),
            analysis=lambda h: True)
    with pytest.raises(ForecastFileError) as err:
        load_forecast(gap, geostrophic=True)
    assert str(err.value) == (
        f'{gap}: member 3 of z is missing at valid 2012-09-24T12:00Z but present at '
        '2012-09-24T00:00Z: every step needs every member (valid 2012-09-24T12:00Z is of the '
        'run 2012-09-24T12:00Z, 2012-09-24T00:00Z of 2012-09-24T00:00Z)')


def test_netcdf_runs_are_its_forecast_reference_time(files, tmp_path):
    an = load_forecast(files['analyses'], 250)
    path = tmp_path / 'analyses.nc'
    write_netcdf(an, path)  # forecast_reference_time on the time dimension
    with netCDF4.Dataset(path) as ds:
        runs = ds.variables['forecast_reference_time']
        assert runs.dimensions == ('time',) and runs.standard_name == 'forecast_reference_time'
        np.testing.assert_array_equal(runs[:], [t.timestamp() for t in VALID])
    back = load_forecast(path)
    assert back.provenance == an.provenance and back.valid_times == VALID
    assert inspect(path)[-3:] == [f'  run 2011-12-16 {h}:00 UTC: step 0 h, valid 2011-12-16 '
                                  f'{h}:00' for h in ('00', '06', '12')]
    fc_path = tmp_path / 'forecast.nc'
    write_netcdf(load_forecast(files['forecast'], 250), fc_path)  # one run: a scalar
    with netCDF4.Dataset(fc_path) as ds:
        assert ds.variables['forecast_reference_time'].dimensions == ()
    assert load_forecast(fc_path).provenance == tuple(
        {'run': ISO[RUN], 'step': s} for s in ('12', '18', '24'))
    assert inspect(fc_path)[-1] == ('  run 2011-12-15 12:00 UTC: steps 12, 18, 24 h (3 valid '
                                    'times), valid 2011-12-16 00:00 .. 2011-12-16 12:00')
    # Two files of one valid time from two runs: refused, or the latest read.
    older, newer = tmp_path / 'older.nc', tmp_path / 'newer.nc'
    fc = load_forecast(files['forecast'], 250)
    write_netcdf(fc.step(1), older)
    write_netcdf(an.step(1).replace(east_mps=an.east_mps[1:2] * 0.5), newer)
    with pytest.raises(ForecastFileError) as err:
        load_forecast([older, newer])
    assert str(err.value) == f'{older} + {newer}: {REFUSAL}'
    latest = load_forecast([newer, older], runs='latest')
    assert latest.provenance == ({'run': ISO[VALID[1]], 'step': '0'},)
    np.testing.assert_allclose(latest.east_mps, an.east_mps[1:2] * 0.5, atol=1e-5)
    # A global attribute in ISO 8601 (as the watched directory reads it): one run.
    attr = tmp_path / 'attr.nc'
    write_netcdf(an.replace(step_attributes=(), attributes={}), attr)
    with netCDF4.Dataset(attr, 'a') as ds:
        ds.forecast_reference_time = '2011-12-15T12:00Z'
    assert load_forecast(attr).provenance == tuple(
        {'run': ISO[RUN], 'step': s} for s in ('12', '18', '24'))
    with netCDF4.Dataset(attr, 'a') as ds:
        ds.forecast_reference_time = 'yesterday'
    with pytest.raises(ForecastFileError) as err:
        load_forecast(attr)
    assert str(err.value) == (f"{attr}: forecast_reference_time 'yesterday' is not ISO 8601 "
                              '(e.g. 2026-12-20T06:00Z)')
    # Without a run variable: unknown runs, no provenance (and members stack as before).
    plain = tmp_path / 'plain.nc'
    write_netcdf(an.replace(step_attributes=(), attributes={}), plain)
    assert load_forecast(plain).provenance == ()
    assert inspect(plain)[-1] == '  runs unknown (no forecast_reference_time): 3 valid time(s)'


def later_runs(var):
    var.units = 'seconds since 2011-12-17 00:00:00'
    var[:] = 0.0


@pytest.mark.parametrize('edit, message', [
    (lambda ds: ds.createVariable('forecast_reference_time', 'f8', ('member',)),
     "forecast_reference_time has dimensions ('member',), expected none (one run) or the "
     'time dimension (time): one run per valid time'),
    (lambda ds: later_runs(ds.variables['forecast_reference_time']),
     'the step valid 2011-12-16T00:00Z is of a later run (2011-12-17T00:00Z): a run precedes '
     'its valid times'),
])
def test_bad_netcdf_runs_are_one_line(files, tmp_path, edit, message):
    path = tmp_path / 'bad.nc'
    an = load_forecast(files['analyses'], 250)
    if 'member' in message:
        write_netcdf(an.replace(step_attributes=(), attributes={}), path)
    else:
        write_netcdf(an, path)
    with netCDF4.Dataset(path, 'a') as ds:
        edit(ds)
    with pytest.raises(ForecastFileError) as err:
        load_forecast(path)
    assert str(err.value) == f'{path}: {message}'


def test_each_steps_run_and_step_travel_in_the_documents(files):
    an = load_forecast(files['analyses'], 250)
    doc = decode(encode(ensemble_to_doc(an)), 'msgs_json/EnsembleWindGrid')
    assert doc['step_attributes'] == [{'run': ISO[t]} for t in VALID]
    assert doc['attributes']['step'] == '0'  # shared by every step
    back = doc_to_ensemble(doc)
    assert back.provenance == an.provenance
    intervals = quantify(back)
    assert intervals.provenance == an.provenance
    assert intervals.step(2).provenance == (an.provenance[2],)
    grid = decode(encode(intervals_to_doc(intervals)), 'msgs_json/WindIntervalGrid')
    assert grid['provenance'] == [{'run': ISO[t], 'step': '0'} for t in VALID]
    assert doc_to_intervals(grid).provenance == an.provenance
    assert forecast_info(doc_to_intervals(grid))['provenance'][1] == {
        'valid_time': ISO[VALID[1]], 'run': ISO[VALID[1]], 'step': '0'}
    # Documents without them (written before) still read, without provenance.
    old = {k: v for k, v in grid.items() if k != 'provenance'}
    assert doc_to_intervals(decode(encode(old))).provenance == ()
    with pytest.raises(MessageError, match='provenance'):
        encode({**grid, 'provenance': [{'run': ISO[RUN], 'model': 'x'}] * 3})


def test_the_ingest_node_refuses_mixed_runs_unless_told_latest(ros, files):
    node = ros.add(WindIngestNode(context=ros.context, parameter_overrides=[
        Parameter('source', value='file'), Parameter('file', value=str(files['mixed'])),
        Parameter('level_hpa', value=250.0), Parameter('poll_period_s', value=0.0)]))
    assert ros.spin_until(lambda: ros.errors('wind_ingest'), 60.0)
    assert REFUSAL in ros.errors('wind_ingest')[-1]
    got = ros.listen('/wind/ensemble', LATCHED_QOS)
    node.set_parameters([Parameter('runs', value='latest')])
    assert ros.spin_until(lambda: got, 60.0)
    doc = decode(got[-1].data, 'msgs_json/EnsembleWindGrid')
    assert [a['run'] for a in doc['step_attributes']] == [ISO[RUN], ISO[VALID[1]], ISO[RUN]]
    assert [a['step'] for a in doc['step_attributes']] == ['12', '0', '24']


def test_inspect_lists_the_first_and_last_runs_of_a_long_reanalysis():
    start = datetime(2016, 1, 1, tzinfo=UTC)
    hours = [start.replace(hour=h) for h in range(20)]  # 20 hourly analyses
    lines = runs_lines([(t, t) for t in hours])
    assert len(lines) == LISTED_RUNS + 1  # 12 runs and what is left out between
    assert lines[0] == '  run 2016-01-01 00:00 UTC: step 0 h, valid 2016-01-01 00:00'
    assert lines[9] == '  run 2016-01-01 09:00 UTC: step 0 h, valid 2016-01-01 09:00'
    assert lines[10] == '  ... (8 runs more)'  # 10:00 .. 17:00
    assert lines[11] == '  run 2016-01-01 18:00 UTC: step 0 h, valid 2016-01-01 18:00'
    assert lines[12] == '  run 2016-01-01 19:00 UTC: step 0 h, valid 2016-01-01 19:00'


def undated(path, run, east_mps):
    """A NetCDF file without a time variable, its run a global ``forecast_reference_time``."""
    lat, lon = np.array([40.0, 41.0, 42.0]), np.array([0.0, 1.0, 2.0, 3.0])
    write_netcdf(WindEnsemble.one_step(lat, lon, np.full((2, 3, 4), east_mps),
                                       np.zeros((2, 3, 4)), None, level_pa=25000.0), path)
    with netCDF4.Dataset(path, 'a') as ds:
        ds.forecast_reference_time = run
    return path


def test_undated_files_of_two_runs_are_refused_in_one_line(tmp_path, capsys):
    u0 = undated(tmp_path / 'u0.nc', '2016-01-09T00:00Z', 1.0)
    u1 = undated(tmp_path / 'u1.nc', '2016-01-09T06:00Z', 2.0)
    refusal = (f'{u0} + {u1}: valid time unknown comes from 2 runs (2016-01-09T00:00Z, '
               '2016-01-09T06:00Z): give one run per valid time, or --runs latest '
               '(runs:=latest) to keep the latest')
    with pytest.raises(ForecastFileError) as err:
        load_forecast([u0, u1])
    assert str(err.value) == refusal
    code = planner_main(['plan', '--input', str(u0), str(u1), '--level', '250', '--origin',
                         '41,0', '--destination', '41,3', '-o', str(tmp_path / 'r.json'), '-q'])
    assert code == 2 and capsys.readouterr().err.strip().splitlines() == [
        f'interval_planner: error: {refusal}']
    r0, r1 = (datetime(2016, 1, 9, h, tzinfo=UTC) for h in (0, 6))
    with pytest.raises(ForecastFileError) as err:
        choose_runs({None: {r1: 1, r0: 2}}, 'one', 'F')
    assert str(err.value).startswith('F: valid time unknown comes from 2 runs '
                                     '(2016-01-09T00:00Z, 2016-01-09T06:00Z): ')
    assert choose_runs({None: {r1: 1, r0: 2}}, 'latest', 'F') == {None: (r1, 1)}
    latest = load_forecast([u0, u1], runs='latest')  # the 06Z file, its members
    np.testing.assert_array_equal(latest.east_mps, np.full((1, 2, 3, 4), 2.0))


def test_a_chosen_valid_time_reads_alike_from_grib_and_netcdf(files, tmp_path):
    """a: run 12Z, valid 00/06/12; b: analyses valid 06/12 (runs 06Z, 12Z). Valid 00 is
    held by one run: both readers read it; 06 (two runs) is refused by both; a valid time
    neither holds: the same one line."""
    b_grib = tmp_path / 'b.grib'
    rewrite(UV4, b_grib, lambda h: eccodes.codes_get(h, 'step') in (18, 24),
            analysis=lambda h: True)
    a_nc, b_nc = tmp_path / 'a.nc', tmp_path / 'b.nc'
    write_netcdf(load_forecast(files['forecast'], 250), a_nc)
    write_netcdf(load_forecast(b_grib, 250), b_nc)
    pairs = {'grib': [files['forecast'], b_grib], 'netcdf': [a_nc, b_nc]}
    expected = load_forecast(files['forecast'], 250).step(0)
    for kind, paths in pairs.items():
        one = load_forecast(paths, 250, valid_time=VALID[0])
        assert one.valid_times == (VALID[0],), kind
        assert one.provenance == ({'run': ISO[RUN], 'step': '12'},), kind
        np.testing.assert_allclose(one.east_mps, expected.east_mps, atol=1e-4)
        label = ' + '.join(str(p) for p in paths)
        with pytest.raises(ForecastFileError) as err:
            load_forecast(paths, 250, valid_time=VALID[1])
        assert str(err.value) == f'{label}: {REFUSAL}', kind
        latest = load_forecast(paths, 250, valid_time=VALID[1], runs='latest')
        assert latest.provenance == ({'run': ISO[VALID[1]], 'step': '0'},), kind
        with pytest.raises(ForecastFileError) as err:
            load_forecast(paths, 250, valid_time='2011-12-16T03:00Z')
        assert str(err.value) == (f'{label}: no step valid at 2011-12-16T03:00Z; valid times '
                                  'are 2011-12-16T00:00Z, 2011-12-16T06:00Z, '
                                  '2011-12-16T12:00Z'), kind
