"""Levels in the forecast (issue 23, item 1): several pressure levels of u, v and, where the
file has it, temperature t, read from GRIB and NetCDF as a stack (one WindEnsemble per
level, pressure descending), listed by ``inspect``; bad input refused in one line."""

from datetime import timedelta
from pathlib import Path

import netCDF4
import numpy as np
import pytest

from grey_quant import QuantError, quantify
from tests.level_fixtures import (
    LAT,
    LON,
    MEMBERS,
    RUN,
    STEPS_H,
    T_LEVELS_HPA,
    expected,
    write_levels_grib,
    write_levels_netcdf,
)
from wind_ingest import EnsembleError, ForecastFileError, WindEnsemble, load_forecast
from wind_ingest import cli as ingest_cli
from wind_ingest.backends import open_levels, pressure_levels
from wind_ingest.grids import Area
from wind_ingest.levels import (
    check_levels_hpa,
    check_stack,
    levels_lines,
    parse_levels_hpa,
    wind_levels,
)
from wind_ingest.load import load_levels

DATA = Path(__file__).parent / 'data'
UV = DATA / 'ecmwf_oper_uv_pl_20111215T12_step12_metview.grib'  # u/v on 11 levels, no t
GFS = DATA / 'gfs_250hPa_uv_gh.grib2'  # u/v/gh at 250 hPa only



@pytest.fixture(scope='module')
def grib_levels(tmp_path_factory):
    return write_levels_grib(tmp_path_factory.mktemp('levels') / 'levels.grib2')


def check_synthetic(stack, levels=(300, 250, 200)):
    assert [e.level_pa for e in stack] == [100.0 * v for v in levels]
    for e, level in zip(stack, levels, strict=True):
        assert e.shape == (2, MEMBERS, LAT.size, LON.size)
        assert e.valid_times == tuple(RUN + timedelta(hours=h) for h in STEPS_H)
        np.testing.assert_array_equal(e.east_mps, expected('u', level))
        np.testing.assert_array_equal(e.north_mps, expected('v', level))
        if level in T_LEVELS_HPA:
            np.testing.assert_array_equal(e.temperature_k, expected('t', level))
        else:
            assert e.temperature_k is None


# -- GRIB --------------------------------------------------------------------------------


def test_grib_every_level_with_winds_is_read_with_its_temperature(grib_levels):
    stack = load_levels(grib_levels)
    check_synthetic(stack)  # 500 hPa has t alone: no winds, no level of the stack


def test_grib_levels_asked_in_any_order_come_pressure_descending(grib_levels):
    check_synthetic(load_levels(grib_levels, [200, 300]), levels=(300, 200))


def test_each_level_equals_the_one_level_reader(grib_levels):
    """The stack's reading (one scan for all levels) against the one-level path."""
    for e in load_levels(grib_levels, area=Area(47.0, 49.0, 11.0, 14.0)):
        alone = load_forecast(grib_levels, e.level_pa / 100.0, Area(47.0, 49.0, 11.0, 14.0),
                              temperature=True)
        np.testing.assert_array_equal(e.lat_deg, [47.0, 48.0, 49.0])
        for name in ('lat_deg', 'lon_deg', 'east_mps', 'north_mps'):
            np.testing.assert_array_equal(getattr(e, name), getattr(alone, name))
        assert (e.temperature_k is None) == (alone.temperature_k is None)
        if e.temperature_k is not None:
            np.testing.assert_array_equal(e.temperature_k, alone.temperature_k)
            np.testing.assert_array_equal(
                e.temperature_k, expected('t', e.level_pa / 100.0, e.lat_deg, e.lon_deg))
        assert e.forecast_id == alone.forecast_id and e.attributes == alone.attributes


def test_one_level_reads_its_temperature_on_request(grib_levels):
    e = load_forecast(grib_levels, 250, valid_time='2024-01-01T06:00Z', temperature=True)
    assert e.n_steps == 1
    np.testing.assert_array_equal(e.temperature_k, expected('t', 250)[1:])
    plain = load_forecast(grib_levels, 250, valid_time='2024-01-01T06:00Z')  # as before
    assert plain.temperature_k is None
    np.testing.assert_array_equal(plain.east_mps, e.east_mps)


def test_the_real_ecmwf_file_gives_eleven_levels_without_temperature():
    stack = load_levels(UV)
    assert [e.level_pa / 100.0 for e in stack] == [1000, 925, 850, 700, 500, 400, 300, 250,
                                                    200, 150, 100]
    assert all(e.temperature_k is None for e in stack)
    at_250 = load_forecast(UV, 250)
    np.testing.assert_array_equal(stack[7].east_mps, at_250.east_mps)
    speed = np.hypot(stack[7].east_mps, stack[7].north_mps).max()
    assert 90.0 < speed < 100.0  # the jet of the file's description, ~96 m/s


@pytest.mark.parametrize('levels, match', [
    ([275, 250], r'levels\.grib2: no u/v at 275 hPa; it has u/v at 300, 250, 200 hPa$'),
    ([500], r'no u/v at 500 hPa; it has u/v at 300, 250, 200 hPa$'),
    ([250, 250.0], 'levels_hpa: 250 hPa given twice, expected each level once'),
    ([], 'levels_hpa holds 0 levels, expected 1 to 100'),
    ([0], r'levels_hpa: level 0, expected a pressure in 0 < p <= 1100 hPa'),
    ('250', "levels_hpa='250', expected a list of pressure levels in hPa"),
], ids=['absent', 't-only', 'twice', 'empty', 'zero', 'text'])
def test_bad_levels_are_refused_in_one_line(grib_levels, levels, match):
    with pytest.raises(ForecastFileError, match=match) as info:
        load_levels(grib_levels, levels)
    assert '\n' not in str(info.value)


def test_a_one_level_forecast_asked_for_levels_names_its_level():
    with pytest.raises(ForecastFileError, match=r'gfs_250hPa_uv_gh\.grib2: no u/v at 300, 200 '
                                                r'hPa; it has u/v at 250 hPa$'):
        load_levels(GFS, [200, 250, 300])
    (only,) = load_levels(GFS)  # every level: the one it has
    assert only.level_pa == 25000.0 and only.temperature_k is None


def test_files_with_winds_at_different_levels_are_refused(grib_levels):
    with pytest.raises(ForecastFileError, match=r'grib2: u/v at 250 hPa, .*levels\.grib2 at '
                                                r'300, 250, 200 hPa: give the levels every '
                                                r'file holds'):
        load_levels([grib_levels, GFS])


def test_geostrophic_levels_read_geopotential_levels():
    ens = DATA / 'ecmwf_ens51_z500_20120920T00_step96_metview.grib'
    (z500,) = load_levels(ens, geostrophic=True)
    alone = load_forecast(ens, 500, geostrophic=True)
    np.testing.assert_array_equal(z500.east_mps, alone.east_mps)
    assert z500.n_members == 51
    with pytest.raises(ForecastFileError, match='no z or gh on pressure levels'):
        load_levels(UV, geostrophic=True)


# -- NetCDF ------------------------------------------------------------------------------


def test_netcdf_levels_and_temperature_on_its_own_level_axis(tmp_path):
    path = tmp_path / 'levels.nc'
    write_levels_netcdf(path)
    check_synthetic(load_levels(path))
    check_synthetic(load_levels(path, [300, 200]), levels=(300, 200))
    one = load_forecast(path, 250, temperature=True)
    np.testing.assert_array_equal(one.temperature_k, expected('t', 250))
    assert load_forecast(path, 250).temperature_k is None  # the winds alone, as before


def test_netcdf_temperature_in_celsius_is_converted_and_levels_in_pa_read(tmp_path):
    path = tmp_path / 'celsius.nc'
    write_levels_netcdf(path, t_units='degC', level_units='Pa')
    stack = load_levels(path, [250])
    np.testing.assert_allclose(stack[0].temperature_k, expected('t', 250), atol=1e-9)


def test_netcdf_a_level_it_does_not_hold_lists_its_levels(tmp_path):
    path = tmp_path / 'levels.nc'
    write_levels_netcdf(path)
    with pytest.raises(ForecastFileError, match=r'levels\.nc: no u/v at 850 hPa; it has u/v '
                                                r'at 300, 250, 200 hPa$'):
        load_levels(path, [850, 250])


def test_netcdf_of_one_level_of_unknown_pressure_has_no_levels_to_stack(tmp_path):
    path = tmp_path / 'flat.nc'
    with netCDF4.Dataset(path, 'w') as ds:
        for name, size in (('lat', 3), ('lon', 3)):
            ds.createDimension(name, size)
            ds.createVariable(name, 'f8', (name,))[:] = np.arange(3.0)
        for name in ('u', 'v'):
            var = ds.createVariable(name, 'f8', ('lat', 'lon'))
            var.units = 'm s-1'
            var[:] = np.ones((3, 3))
    assert pressure_levels(path) == {}
    with pytest.raises(ForecastFileError, match=r'flat\.nc: no u/v at a known pressure level'):
        load_levels(path)
    with pytest.raises(ForecastFileError, match=r'flat\.nc: no u/v at a known pressure level'):
        load_levels(path, [250])


def test_a_netcdf_written_with_temperature_reads_back(tmp_path):
    from wind_ingest import write_netcdf
    stack = load_levels(Path(DATA / 'ecmwf_oper_uv_pl_20111215T12_step12_metview.grib'), [250])
    e = stack[0].replace(temperature_k=np.full(stack[0].shape, 221.5))
    write_netcdf(e, tmp_path / 'one.nc')
    back = load_forecast(tmp_path / 'one.nc', temperature=True)
    np.testing.assert_array_equal(back.temperature_k, e.temperature_k)
    (level,) = load_levels(tmp_path / 'one.nc')  # a scalar level variable: its one level
    assert level.level_pa == 25000.0


def test_netcdf_temperature_on_other_dimensions_is_refused(tmp_path):
    """t of one time beside winds of two: refused, not paired with either step."""
    path = tmp_path / 'odd.nc'
    write_levels_netcdf(path)
    with netCDF4.Dataset(path, 'a') as ds:
        ds.renameVariable('ta', 'ta_old')
        ds['ta_old'].delncattr('standard_name')  # no temperature any more: t is
        var = ds.createVariable('t', 'f8', ('level', 'member', 'lat', 'lon'))
        var.units = 'K'
        var[:] = 250.0
    with pytest.raises(ForecastFileError, match=r"odd\.nc: t has dimensions \(None, 'member', "
                                                r"'lat', 'lon'\), the winds \('time', 'member', "
                                                r"'lat', 'lon'\): air temperature must lie on "
                                                r"the winds' grid$"):
        load_levels(path, [250])


# -- the stack ---------------------------------------------------------------------------


def level(pa, n_lat=3, members=2, hours=0.0):
    lat = np.arange(n_lat, dtype=float)
    shape = (members, n_lat, 4)
    return WindEnsemble.one_step(lat, np.arange(4.0), np.zeros(shape), np.zeros(shape),
                                 RUN + timedelta(hours=hours), level_pa=pa)


@pytest.mark.parametrize('stack, match', [
    ((), 'stack of tuple of 0, expected a sequence of one forecast per pressure level'),
    ((level(25000.0), 'x'), 'stack holds a str, expected WindEnsemble only'),
    ((level(25000.0), level(30000.0)), r'levels of the stack are 25000, 30000 Pa, expected '
                                       r'pressure descending'),
    ((level(25000.0), level(25000.0)), 'expected pressure descending .* each level once'),
    ((level(30000.0), level(None)), 'level 1 of the stack has no pressure'),
    ((level(30000.0), level(25000.0, n_lat=4)), r'level 250 hPa \(stack item 1\) is on a grid '
                                                r'of 4 x 4 nodes .*, level 300 hPa on 3 x 4'),
    ((level(30000.0), level(25000.0, hours=6)), r'level 250 hPa \(stack item 1\) is valid at '
                                                r'.*06:00.*, level 300 hPa at .*00:00'),
    ((level(30000.0), level(25000.0, members=3)), 'level 250 hPa .* has 3 members, level 300 '
                                                  'hPa 2: the levels share their members'),
], ids=['empty', 'other-kind', 'ascending', 'twice', 'no-pressure', 'grid', 'times',
        'members'])
def test_a_stack_that_is_not_one_forecast_is_refused(stack, match):
    with pytest.raises(EnsembleError, match=match) as info:
        check_stack(stack)
    assert '\n' not in str(info.value)


def test_a_stack_of_intervals_is_checked_alike():
    good = check_stack((level(30000.0), level(25000.0)))
    intervals = [quantify(e) for e in good]
    assert check_stack(intervals) == tuple(intervals)
    with pytest.raises(QuantError, match='expected pressure descending'):
        check_stack(intervals[::-1])
    (alone,) = check_stack([level(None)])  # one level may be of unknown pressure
    assert alone.level_pa is None


def test_open_levels_checks_the_stack_it_reads(grib_levels):
    stack = open_levels(grib_levels, [300.0])
    assert len(stack) == 1 and stack[0].level_pa == 30000.0


# -- level lists and inspect --------------------------------------------------------------


def test_level_lists_parse_and_refuse_in_one_line():
    assert parse_levels_hpa('') == ()
    assert parse_levels_hpa(' all ') is None
    assert parse_levels_hpa('250, 300,200') == (300.0, 250.0, 200.0)
    assert check_levels_hpa([850, 1000]) == (1000.0, 850.0)
    with pytest.raises(EnsembleError, match=r"levels '250,x', expected pressure levels in hPa "
                                            r'separated by commas \(e.g. 200,250,300\) or all'):
        parse_levels_hpa('250,x')
    with pytest.raises(EnsembleError, match='levels: level 5000.0, expected a pressure'):
        parse_levels_hpa('5000')


def test_wind_levels_need_both_components():
    held = {250.0: {'u', 'v', 't'}, 300.0: {'u'}, 500.0: {'z', 't'}, 850.0: {'u', 'v'}}
    assert wind_levels(held) == [850.0, 250.0]
    assert wind_levels(held, geostrophic=True) == [500.0]


def test_inspect_lists_every_pressure_level_with_its_variables(grib_levels, tmp_path, capsys):
    assert pressure_levels(grib_levels) == {200.0: {'u', 'v'}, 250.0: {'u', 'v', 't'},
                                            300.0: {'u', 'v', 't'}, 500.0: {'t'}}
    assert ingest_cli.main(['inspect', str(grib_levels)]) == 0
    out = capsys.readouterr().out.splitlines()
    tail = out[out.index('  pressure levels: 4 (500, 300, 250, 200 hPa); u/v at 3, t at 2 of '
                         'them (a stack reads the levels with u/v, t where it is)'):]
    assert tail[1:] == ['    500 hPa: t', '    300 hPa: t, u, v', '    250 hPa: t, u, v',
                        '    200 hPa: u, v']
    nc = tmp_path / 'levels.nc'
    write_levels_netcdf(nc)
    assert pressure_levels(nc) == {200.0: {'u', 'v'}, 250.0: {'u', 'v', 't'},
                                   300.0: {'u', 'v', 't'}}
    assert ingest_cli.main(['inspect', str(nc)]) == 0
    out = capsys.readouterr().out.splitlines()
    first = out.index(levels_lines(pressure_levels(nc))[0])
    assert out[first:first + 4] == levels_lines(pressure_levels(nc))
    assert out[first + 1:first + 4] == ['    300 hPa: t, u, v', '    250 hPa: t, u, v',
                                        '    200 hPa: u, v']
    assert levels_lines(pressure_levels(UV))[0].startswith('  pressure levels: 11 (1000, 925')


def test_inspect_reads_the_stack_the_node_would_publish(grib_levels, capsys):
    assert ingest_cli.main(['inspect', str(grib_levels), '--levels', '300,200']) == 0
    out = capsys.readouterr().out.splitlines()
    head = out.index(f'{grib_levels}: a stack of 2 levels (300, 200 hPa)')
    lines = []
    for level in (300, 200):
        speed = np.hypot(expected('u', level), expected('v', level)).max()
        t = expected('t', level)
        temperature = (f'temperature {t.min():.1f}..{t.max():.1f} K' if level in T_LEVELS_HPA
                       else 'no temperature')
        lines.append(f'  {level} hPa: 2 steps, 2 members, 5 x 7 nodes, wind up to '
                     f'{speed:.1f} m/s, {temperature}')
    assert out[head + 1:] == lines
    assert ingest_cli.main(['inspect', str(grib_levels), '--levels', 'all']) == 0
    assert 'a stack of 3 levels (300, 250, 200 hPa)' in capsys.readouterr().out


@pytest.mark.parametrize('levels, message', [
    ('', "--levels '', expected pressure levels in hPa (200,250,300) or all"),
    ('250,high', "levels '250,high', expected pressure levels in hPa separated by commas"),
    ('850', 'no u/v at 850 hPa; it has u/v at 300, 250, 200 hPa'),
], ids=['empty', 'word', 'absent'])
def test_inspect_refuses_bad_levels_in_one_line(grib_levels, capsys, levels, message):
    assert ingest_cli.main(['inspect', str(grib_levels), '--levels', levels]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count('\n') == 1


@pytest.mark.parametrize('content, match', [
    (b'', 'empty file, expected GRIB or NetCDF'),
    (b'GRIB' + bytes(60), r'GRIB message 1 is unreadable or truncated|no GRIB messages'),
    (b'root:x:0:0:root:/root:/bin/bash\n', r'neither GRIB nor NetCDF \(it starts with text\)'),
    (b'CDF\x01' + bytes(12), 'NetCDF|truncated'),
], ids=['empty', 'truncated-grib', 'text', 'truncated-netcdf'])
def test_hostile_files_asked_for_levels_are_one_line(tmp_path, content, match):
    path = tmp_path / 'forecast.bin'
    path.write_bytes(content)
    for levels in (None, [250]):
        with pytest.raises(ForecastFileError, match=match) as info:
            load_levels(path, levels)
        assert '\n' not in str(info.value) and str(path) in str(info.value)


def test_a_stack_must_be_a_sequence_of_models(grib_levels):
    (e,) = load_levels(grib_levels, [250])
    with pytest.raises(EnsembleError, match='stack of WindEnsemble, expected a sequence of one '
                                            'forecast per pressure level'):
        check_stack(e)
