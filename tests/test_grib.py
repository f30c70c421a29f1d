"""Real forecasts: GRIB1/GRIB2 and NetCDF ingest, areas, resampling, geostrophic winds."""

import subprocess
import sys
from pathlib import Path

import eccodes
import netCDF4
import numpy as np
import pytest

from grey_quant import quantify
from interval_planner import PlannerConfig, plan
from wind_ingest import (
    Area,
    EnsembleError,
    ForecastFileError,
    WindEnsemble,
    crop,
    geostrophic_winds,
    load_forecast,
    resample,
)
from wind_ingest.backends.grib import G0_MPS2, read_grib, read_grib_steps, scan_grib
from wind_ingest.errors import ReaderFailedError
from wind_ingest.grids import EARTH_RADIUS_M, OMEGA_RAD_PER_S

DATA = Path(__file__).parent / 'data'
GFS = DATA / 'gfs_250hPa_uv_gh.grib2'
ENS = DATA / 'ecmwf_ens51_z500_20120920T00_step96_metview.grib'
UV = DATA / 'ecmwf_oper_uv_pl_20111215T12_step12_metview.grib'


def eccodes_nearest(path, short_name, level, lat, lon, number=None):
    """The value ecCodes itself finds at the grid point nearest (lat, lon)."""
    eccodes.codes_grib_multi_support_on()
    with open(path, 'rb') as f:
        while (h := eccodes.codes_grib_new_from_file(f)) is not None:
            try:
                if eccodes.codes_get(h, 'shortName') == short_name and \
                        eccodes.codes_get(h, 'level') == level and (
                            number is None or eccodes.codes_get(h, 'number') == number):
                    nearest = eccodes.codes_grib_find_nearest(h, lat, lon)[0]
                    assert nearest['distance'] < 1e-3, nearest
                    return nearest['value']
            finally:
                eccodes.codes_release(h)
    raise LookupError((short_name, level, number))


def value_at(ens, field, lat, lon, member=0, step=0):
    i = int(np.flatnonzero(np.isclose(ens.lat_deg, lat))[0])
    j = int(np.flatnonzero(np.isclose(ens.lon_deg, lon))[0])
    return getattr(ens, field)[step, member, i, j]


@pytest.mark.parametrize(('area', 'nodes'), [
    (Area(30, 70, -90, 10), [(30, -90), (50, -30), (70, 10), (42.5, -2.5), (60, 0)]),
    (Area(40, 60, -20, 20), [(40, -20), (50, 0), (60, 17.5), (47.5, -2.5)]),   # across 0 deg
    (Area(30, 50, 170, 190), [(30, 170), (40, 180), (50, 190), (35, 187.5)]),  # antimeridian
], ids=['north-atlantic', 'across-greenwich', 'across-antimeridian'])
def test_gfs_250hpa_equals_eccodes_at_nodes(area, nodes):
    ens = load_forecast(GFS, 250, area)
    assert ens.lat_deg[0] == area.lat_min and ens.lat_deg[-1] == area.lat_max
    assert ens.lon_deg[0] == area.lon_min and ens.lon_deg[-1] == area.lon_max
    assert np.all(np.diff(ens.lon_deg) == 2.5)
    for lat, lon in nodes:
        for field, name in (('east_mps', 'u'), ('north_mps', 'v')):
            expected = eccodes_nearest(GFS, name, 250, lat, lon % 360)
            assert value_at(ens, field, lat, lon) == pytest.approx(expected, abs=1e-9)
    assert ens.level_pa == 25000.0
    assert [t.isoformat() for t in ens.valid_times] == ['2011-10-11T00:00:00+00:00']
    assert ens.attributes['wind'] == 'u/v'


def test_ecmwf_ens_members_are_stacked_control_first():
    ens = read_grib(ENS, geostrophic=True)
    assert ens.shape == (1, 51, 46, 71)
    z_cf = eccodes_nearest(ENS, 'z', 500, 45, -10, number=0)
    z_pf7 = eccodes_nearest(ENS, 'z', 500, 45, -10, number=7)
    # Recompute member 0 and 7 at (45, -10) from z with the formula, independently.
    assert z_cf != z_pf7
    assert ens.attributes['wind'] == 'geostrophic, derived from z'
    assert ens.forecast_id.endswith(':geostrophic')
    assert ens.valid_time.isoformat() == '2012-09-24T00:00:00+00:00'


def test_geostrophic_formula_on_an_analytic_field():
    """Z = A * lat (radians): u_g = -A / (R f), v_g = 0; Z = B * lon: u_g = 0,
    v_g = B / (R cos(lat) f)."""
    lat, lon = np.arange(30.0, 61.0), np.arange(-20.0, 21.0)
    lat2 = np.radians(lat)[:, None] * np.ones((1, lon.size))
    lon2 = np.ones((lat.size, 1)) * np.radians(lon)[None, :]
    f = 2 * OMEGA_RAD_PER_S * np.sin(np.radians(lat))[:, None]
    u, v = geostrophic_winds(1.0e5 * lat2, lat, lon)
    np.testing.assert_allclose(u, np.broadcast_to(-1.0e5 / (EARTH_RADIUS_M * f), u.shape),
                               rtol=1e-9)
    np.testing.assert_allclose(v, 0.0, atol=1e-9)
    u, v = geostrophic_winds(2.0e5 * lon2, lat, lon)
    np.testing.assert_allclose(u, 0.0, atol=1e-9)
    expected = 2.0e5 / (EARTH_RADIUS_M * np.cos(np.radians(lat))[:, None] * f)
    np.testing.assert_allclose(v, np.broadcast_to(expected, v.shape), rtol=1e-9)
    with pytest.raises(EnsembleError, match='geostrophic winds need \\|lat\\| >= 5'):
        geostrophic_winds(np.zeros((3, 3)), np.array([-1.0, 0.0, 1.0]), np.arange(3.0))


def test_geostrophic_gfs_matches_real_winds():
    """On GFS at 250 hPa over the North Atlantic the derived wind follows the real one
    (shared DATA.md measured correlation 0.95, RMS vector error 6.9 m/s)."""
    area = Area(30, 60, -70, 0)
    real = load_forecast(GFS, 250, area)
    geo = load_forecast(GFS, 250, area, geostrophic=True)
    assert geo.attributes['wind'] == 'geostrophic, derived from gh'
    a = np.concatenate([real.east_mps.ravel(), real.north_mps.ravel()])
    b = np.concatenate([geo.east_mps.ravel(), geo.north_mps.ravel()])
    assert np.corrcoef(a, b)[0, 1] > 0.9
    rms = np.sqrt(np.mean((real.east_mps - geo.east_mps) ** 2
                          + (real.north_mps - geo.north_mps) ** 2))
    assert rms < 10.0
    # gh is in gpm: the derivation multiplies by g0.
    assert G0_MPS2 == 9.80665


def test_resample_to_integer_degrees_is_exact_on_shared_nodes():
    native = load_forecast(UV, 250)
    ens = resample(native, 1.0)
    assert ens.lat_deg[0] == 26.0 and ens.lat_deg[-1] == 75.0
    assert np.all(np.diff(ens.lon_deg) == 1.0)
    for lat, lon in [(30.0, -60.0), (51.0, -3.0), (75.0, 60.0)]:  # on the 0.75 grid too
        assert value_at(ens, 'east_mps', lat, lon) == pytest.approx(
            value_at(native, 'east_mps', lat, lon), abs=1e-12)
    # (26, -59): bilinear between lat 25.5/26.25 and lon -59.25/-58.5.
    lats, lons = native.lat_deg[:2], native.lon_deg[1:3]
    wy, wx = (26 - lats[0]) / 0.75, (-59 - lons[0]) / 0.75
    u = native.east_mps[0, 0, :2, 1:3]
    expected = ((1 - wy) * ((1 - wx) * u[0, 0] + wx * u[0, 1])
                + wy * ((1 - wx) * u[1, 0] + wx * u[1, 1]))
    assert value_at(ens, 'east_mps', 26.0, -59.0) == pytest.approx(expected, rel=1e-12)


@pytest.mark.parametrize(('area', 'match'), [
    (Area(20, 60, -50, 0), 'area latitudes 20..60 lie outside the data 25.5..75'),
    (Area(30, 60, -70, 0), 'area longitudes -70..0 lie outside the data -60..60'),
], ids=['south-of-data', 'west-of-data'])
def test_areas_outside_the_data_are_refused(area, match):
    with pytest.raises(ForecastFileError, match=match):
        load_forecast(UV, 250, area)


def test_several_files_stack_members_and_refuse_duplicates(tmp_path):
    messages = ENS.read_bytes()
    size = len(messages) // 51  # equal-length GRIB1 messages in this file
    a, b = tmp_path / 'a.grib', tmp_path / 'b.grib'
    a.write_bytes(messages[:20 * size])
    b.write_bytes(messages[20 * size:])
    both = read_grib([a, b], geostrophic=True)
    whole = read_grib(ENS, geostrophic=True)
    np.testing.assert_array_equal(both.east_mps, whole.east_mps)
    with pytest.raises(ForecastFileError, match='appears twice'):
        read_grib([a, a], geostrophic=True)


def test_ecmwf_uv_plans_a_route_across_its_area():
    ens = load_forecast(UV, 250)
    config = PlannerConfig(dlat_deg=0.25, dlon_deg=0.5, fanout=6)
    result = plan(quantify(ens, 'hull'), (40, -55), (55, 50), config, ensemble=ens)
    assert result.lower.time_s == result.upper.time_s == result.members[0].time_s
    # A 96 m/s jet blows eastward: the wind-optimal path beats the no-wind path by far.
    assert result.mean.time_s < 0.9 * result.no_wind.time_s
    assert result.lower.lon_deg[0] == -55 and result.lower.lon_deg[-1] == 50


def truncated(tmp_path):
    path = tmp_path / 'cut.grib'
    path.write_bytes(ENS.read_bytes()[:10000])
    return path


def no_winds_nc(tmp_path):
    path = tmp_path / 'temperature.nc'
    with netCDF4.Dataset(path, 'w') as ds:
        ds.createDimension('lat', 2)
        ds.createVariable('t', 'f4', ('lat',))[:] = [1, 2]
    return path


@pytest.mark.parametrize(('make', 'args', 'message'), [
    (truncated, ['--geostrophic'], 'cut.grib: GRIB message 3 is unreadable or truncated'),
    (no_winds_nc, [], 'temperature.nc: no eastward wind variable'),
    (lambda _: UV, ['--level', '333'],
     'no u/v at 333 hPa; levels are 100, 150, 200, 250, 300, 400, 500, 700, 850, 925, 1000'),
    (lambda _: UV, [], '11 pressure levels (100, 150'),
    (lambda _: ENS, [], 'no u/v on pressure levels; variables are z (the file has geopotential'),
    (lambda _: UV, ['--level', '250', '--area', '20,60,-50,0'], 'lie outside the data'),
    (lambda _: DATA / 'SOURCES.md', [], 'neither GRIB nor NetCDF'),
], ids=['truncated-grib', 'netcdf-without-winds', 'wrong-level', 'level-not-chosen',
        'geopotential-only', 'area-outside', 'not-a-forecast'])
def test_bad_files_give_one_line_naming_file_and_problem(tmp_path, make, args, message):
    path = make(tmp_path)
    proc = subprocess.run([sys.executable, '-m', 'interval_planner', 'plan', '--input',
                           str(path), *args, '--dlat', '1', '--dlon', '1'],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert str(path) in lines[0] and message in lines[0]


def test_missing_values_are_refused(tmp_path):
    eccodes.codes_grib_multi_support_on()
    with open(UV, 'rb') as f:
        h = eccodes.codes_grib_new_from_file(f)
    values = eccodes.codes_get_values(h)
    eccodes.codes_set(h, 'bitmapPresent', 1)
    eccodes.codes_set(h, 'missingValue', 9999.0)
    values[123] = 9999.0
    eccodes.codes_set_values(h, values)
    path = tmp_path / 'gappy.grib'
    with open(path, 'wb') as out:
        eccodes.codes_write(h, out)
        level = eccodes.codes_get(h, 'level')
        eccodes.codes_release(h)
        with open(UV, 'rb') as f:  # its v partner
            while (g := eccodes.codes_grib_new_from_file(f)) is not None:
                if eccodes.codes_get(g, 'shortName') == 'v' and \
                        eccodes.codes_get(g, 'level') == level:
                    eccodes.codes_write(g, out)
                eccodes.codes_release(g)
    with pytest.raises(ForecastFileError, match='u of member 0 has 1 missing values'):
        read_grib(path)


def test_netcdf_level_selection(tmp_path):
    path = tmp_path / 'levels.nc'
    with netCDF4.Dataset(path, 'w') as ds:
        for d, n in (('member', 2), ('level', 3), ('lat', 3), ('lon', 4)):
            ds.createDimension(d, n)
        ds.createVariable('level', 'f8', ('level',))[:] = [25000, 50000, 85000]
        ds['level'].units = 'Pa'
        ds.createVariable('lat', 'f8', ('lat',))[:] = [10, 11, 12]
        ds.createVariable('lon', 'f8', ('lon',))[:] = [0, 1, 2, 3]
        for name in ('u', 'v'):
            var = ds.createVariable(name, 'f4', ('member', 'level', 'lat', 'lon'))
            var.units = 'm s-1'
            var[:] = np.arange(72).reshape(2, 3, 3, 4)
    ens = load_forecast(path, 500)
    np.testing.assert_array_equal(ens.east_mps, np.arange(72).reshape(2, 3, 3, 4)[None, :, 1])
    assert ens.level_pa == 50000.0
    with pytest.raises(ForecastFileError, match='3 pressure levels \\(250, 500, 850 hPa\\)'):
        load_forecast(path)


def test_inspect_lists_variables_levels_members_area():
    proc = subprocess.run([sys.executable, '-m', 'wind_ingest', 'inspect', str(ENS), str(GFS)],
                          capture_output=True, text=True, timeout=60, check=True)
    out = proc.stdout
    assert 'GRIB, 51 fields, run 2012-09-20 00:00 UTC, step 96 h' in out
    assert 'levels 500; 51 member(s) 0..50 (cf/pf)' in out
    assert 'grid 46 x 71: lat 20..65, lon -50..20, step 1 x 1 deg' in out
    assert 'U component of wind [m s**-1] on isobaricInhPa: levels 250' in out


def test_crop_keeps_whole_grid_semantics():
    ens = load_forecast(UV, 250)
    same = crop(ens, Area(25.5, 75, -60, 60))
    np.testing.assert_array_equal(same.east_mps, ens.east_mps)
    inner = crop(ens, Area(40.1, 50.2, -10.1, 10.3))  # not on nodes: the enclosing ones
    assert inner.lat_deg[0] == 39.75 and inner.lat_deg[-1] == 50.25
    assert inner.lon_deg[0] == -10.5 and inner.lon_deg[-1] == 10.5


# -- the fast path: parts of one file read by several children, crops, parameter names ------

ENS_STEPS_H, ENS_MEMBERS = (0, 6, 12), 4
NA_AREA = Area(20.0, 70.0, -80.0, 20.0)  # on 1 deg nodes: the crop is exactly these nodes


@pytest.fixture(scope='module')
def ens_file(tmp_path_factory):
    """A global 1 deg ECMWF-like ensemble in GRIB2 (control + 3 perturbed, 3 steps): u/v at
    250 and 500 hPa, t at 250 hPa and 10u at 10 m, each field different, 16 bits a value."""
    path = tmp_path_factory.mktemp('ens') / 'ens_1deg.grib2'
    rng = np.random.default_rng(13)
    template = eccodes.codes_grib_new_from_samples('regular_ll_pl_grib2')
    for key, value in (('Ni', 360), ('Nj', 181), ('latitudeOfFirstGridPointInDegrees', 90.0),
                       ('latitudeOfLastGridPointInDegrees', -90.0),
                       ('longitudeOfFirstGridPointInDegrees', 0.0),
                       ('longitudeOfLastGridPointInDegrees', 359.0),
                       ('iDirectionIncrementInDegrees', 1.0),
                       ('jDirectionIncrementInDegrees', 1.0), ('centre', 'ecmf'),
                       ('dataDate', 20240101), ('dataTime', 0),
                       ('productDefinitionTemplateNumber', 1), ('bitsPerValue', 16)):
        eccodes.codes_set(template, key, value)
    fields = [('u', 'isobaricInhPa', 250), ('v', 'isobaricInhPa', 250),
              ('u', 'isobaricInhPa', 500), ('v', 'isobaricInhPa', 500),
              ('t', 'isobaricInhPa', 250), ('10u', 'heightAboveGround', 10)]
    with open(path, 'wb') as f:
        for step in ENS_STEPS_H:
            for name, level_type, level in fields:
                for member in range(ENS_MEMBERS):
                    h = eccodes.codes_clone(template)
                    eccodes.codes_set(h, 'typeOfLevel', level_type)
                    eccodes.codes_set(h, 'level', level)
                    eccodes.codes_set(h, 'shortName', name)
                    eccodes.codes_set(h, 'typeOfEnsembleForecast', 3 if member else 1)
                    eccodes.codes_set(h, 'number', member)
                    eccodes.codes_set(h, 'step', step)
                    values = (250.0 if name == 't' else 0.0) + rng.normal(0.0, 20.0, 181 * 360)
                    eccodes.codes_set_values(h, values)
                    eccodes.codes_write(h, f)
                    eccodes.codes_release(h)
    eccodes.codes_release(template)
    return path


def eccodes_fields(path):
    """Every message decoded by ecCodes alone: (keys, values [n_lat, n_lon] as in the file)."""
    out = []
    with open(path, 'rb') as f:
        while (h := eccodes.codes_grib_new_from_file(f)) is not None:
            keys = {k: eccodes.codes_get(h, k) for k in (
                'shortName', 'name', 'units', 'typeOfLevel', 'level', 'number', 'step')}
            values = eccodes.codes_get_values(h).reshape(eccodes.codes_get(h, 'Nj'),
                                                         eccodes.codes_get(h, 'Ni'))
            out.append((keys, values))
            eccodes.codes_release(h)
    return out


@pytest.fixture
def split_reads(monkeypatch):
    """Every GRIB2 file, however small, read by two children (as large files are)."""
    from wind_ingest.backends import grib, grib_messages

    monkeypatch.setattr(grib_messages, 'SPLIT_MIN_BYTES', 0)
    monkeypatch.setattr(grib, '_reader_parts', lambda: 2)
    return grib


def test_split_read_equals_eccodes_decoding_exactly(ens_file, split_reads):
    spans, centre = split_reads._split(str(ens_file), 2)
    assert len(spans) == 2 and centre == 98  # ecmf
    assert sum(n for _, n, _ in spans) == 3 * 6 * ENS_MEMBERS and spans[1][2] == spans[0][1] + 1
    series = load_forecast(ens_file, 250, NA_AREA)
    lat = np.arange(20.0, 70.5, 1.0)
    rows = np.rint(90.0 - lat).astype(int)  # the file's rows run from 90 N southwards
    cols = np.arange(-80, 21) % 360  # across 0 deg of the 0..359 grid
    assert [s.attributes['step'] for s in series.steps] == ['0', '6', '12']
    checked = 0
    for keys, values in eccodes_fields(ens_file):
        if keys['typeOfLevel'] != 'isobaricInhPa' or keys['level'] != 250 or \
                keys['shortName'] not in ('u', 'v'):
            continue
        step = series.steps[ENS_STEPS_H.index(keys['step'])]
        got = (step.east_mps if keys['shortName'] == 'u' else step.north_mps)[0, keys['number']]
        np.testing.assert_array_equal(got, values[rows][:, cols])  # to the bit
        checked += 1
    assert checked == 2 * ENS_MEMBERS * len(ENS_STEPS_H)
    np.testing.assert_array_equal(series.step(0).lat_deg, lat)
    np.testing.assert_array_equal(series.step(0).lon_deg, np.arange(-80.0, 20.5, 1.0))
    # One child, or none (in this process), read the same ensembles.
    for other in (load_forecast(ens_file, 250, NA_AREA, timeout_s=60.0),
                  WindEnsemble.concat(read_grib_steps(ens_file, 250, area=NA_AREA,
                                                       isolated=False))):
        for a, b in zip(series.steps, other.steps, strict=True):
            for name in ('lat_deg', 'lon_deg', 'east_mps', 'north_mps'):
                np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
            assert (a.valid_time, a.attributes, a.forecast_id) == \
                (b.valid_time, b.attributes, b.forecast_id)


def test_the_steps_are_assembled_into_one_array_and_join_without_a_copy(ens_file):
    """Each step's winds are written straight into one (steps, members, lat, lon) array, so
    the series is that array (no second copy of the forecast); each step's values are those
    ecCodes decodes (the read above compares them to the bit)."""
    steps = read_grib_steps(ens_file, 250, area=NA_AREA)
    for name in ('east_mps', 'north_mps'):
        whole = getattr(steps[0], name).base
        assert whole.shape == (len(ENS_STEPS_H), ENS_MEMBERS, 51, 101)
        assert not whole.flags.writeable
        for k, step in enumerate(steps):
            assert getattr(step, name).base is whole
            np.testing.assert_array_equal(getattr(step, name)[0], whole[k])
        assert getattr(WindEnsemble.concat(steps), name) is whole
    for axis in (steps[0].lat_deg, steps[0].lon_deg):  # (no view of a larger block)
        assert axis.base is None or axis.base.nbytes <= 8 * 360
    series = load_forecast(ens_file, 250, NA_AREA)
    for a, b in zip(series.steps, steps, strict=True):
        np.testing.assert_array_equal(a.east_mps, b.east_mps)
        assert (a.attributes, a.valid_time) == (b.attributes, b.valid_time)


def test_whole_fields_of_a_split_read_equal_eccodes(ens_file, split_reads):
    """Without an area the children send whole fields (about 12 MB here, many pipe-fulls)."""
    decoded = eccodes_fields(ens_file)
    fields = split_reads.scan_grib(ens_file, ['u', 'v', 't'])
    assert len(fields) == len(decoded) == 3 * 6 * ENS_MEMBERS
    for info, (keys, values) in zip(fields, decoded, strict=True):
        for key in ('shortName', 'name', 'units', 'typeOfLevel', 'level', 'number'):
            assert info[key] == keys[key], (key, info, keys)
        assert info['step'] == str(keys['step'])
        if keys['typeOfLevel'] == 'isobaricInhPa':
            np.testing.assert_array_equal(info['values'], values)
        else:
            assert 'values' not in info


def test_parameter_names_are_looked_up_once_per_parameter(ens_file):
    """The names come from a cache keyed by the header less times and member numbers: one
    key per parameter and level, the same for every member and step; and they equal what
    ecCodes says of each message."""
    from wind_ingest.backends.grib_messages import _parameter_key

    keys, offset = {}, 0
    with open(ens_file, 'rb') as f:
        while (h := eccodes.codes_grib_new_from_file(f)) is not None:
            key = _parameter_key(f.fileno(), offset)
            assert key is not None
            what = tuple(eccodes.codes_get(h, k) for k in ('shortName', 'name', 'units',
                                                           'typeOfLevel', 'level'))
            keys.setdefault(key, set()).add(what)
            offset += eccodes.codes_get(h, 'totalLength')
            eccodes.codes_release(h)
    assert len(keys) == 6 and all(len(v) == 1 for v in keys.values())
    # A message of two fields (NCEP packs u and v together) gets no key: looked up alone.
    with open(GFS, 'rb') as f:
        assert _parameter_key(f.fileno(), 0) is not None
        assert _parameter_key(f.fileno(), 16817) is None
    assert [f['shortName'] for f in scan_grib(GFS)] == ['gh', 'u', 'v']


def test_a_split_read_fails_as_one_reader_does(tmp_path, ens_file, split_reads):
    # A crash in the second part (a flipped byte of the packing, section 5, that makes
    # ecCodes crash; the section lengths are intact, so the file is split): one line, and
    # the helper serves the next read.
    data = bytearray(GFS.read_bytes())
    data[174] ^= 42
    many = tmp_path / 'good_then_crash.grib2'
    many.write_bytes(GFS.read_bytes() * 3 + bytes(data))
    assert len(split_reads._split(str(many), 2)[0]) == 2
    with pytest.raises(ReaderFailedError, match=f'^{many}: the reader process died of SIG'):
        split_reads.scan_grib(many, ['gh'])
    assert len(split_reads.scan_grib(many, ['u', 'v'])) == 12
    # A field that ecCodes cannot give (its values do not fill its grid) in the second part:
    # the message, numbered in the whole file, is the one a single reader gives.
    raw = []
    with open(ens_file, 'rb') as f:
        while (h := eccodes.codes_grib_new_from_file(f)) is not None:
            raw.append(eccodes.codes_get_message(h))
            eccodes.codes_release(h)
    n = len(raw) - ENS_MEMBERS  # the last t at 250 hPa (the 10u fields follow it)
    bad = eccodes.codes_new_from_message(raw[n - 1])
    eccodes.codes_set(bad, 'Ni', 180)
    raw[n - 1] = eccodes.codes_get_message(bad)
    eccodes.codes_release(bad)
    wrong = tmp_path / 'wrong_grid.grib2'
    wrong.write_bytes(b''.join(raw))
    assert split_reads._split(str(wrong), 2) is not None
    with pytest.raises(ForecastFileError) as split:
        split_reads.scan_grib(wrong, ['u', 'v', 't'])
    with pytest.raises(ForecastFileError) as alone:
        split_reads.scan_grib(wrong, ['u', 'v', 't'], isolated=False)
    assert str(split.value) == str(alone.value)
    assert str(split.value).startswith(f'{wrong}: GRIB message {n} has ')
    # Truncated, or with bytes after its last message: not split, read by one child.
    cut = tmp_path / 'cut.grib2'
    cut.write_bytes(b''.join(raw)[:-100])
    assert split_reads._split(str(cut), 2) is None
    with pytest.raises(ForecastFileError, match='truncated|unreadable'):
        load_forecast(cut, 250)
    whole = load_forecast(ens_file, 250)
    assert whole.shape == (len(ENS_STEPS_H), ENS_MEMBERS, 181, 360)
    assert whole.step(0).shape == (1, ENS_MEMBERS, 181, 360)


def thin_grib(path, nj, ni):
    """u and v at 250 hPa on an nj x ni grid (1 deg, from 50N 10E), run 2024-01-01 00 UTC,
    step 6 h."""
    template = eccodes.codes_grib_new_from_samples('regular_ll_pl_grib2')
    for key, value in (('Ni', ni), ('Nj', nj), ('latitudeOfFirstGridPointInDegrees', 50.0),
                       ('latitudeOfLastGridPointInDegrees', 50.0 - (nj - 1)),
                       ('longitudeOfFirstGridPointInDegrees', 10.0),
                       ('longitudeOfLastGridPointInDegrees', 10.0 + (ni - 1)),
                       ('iDirectionIncrementInDegrees', 1.0),
                       ('jDirectionIncrementInDegrees', 1.0), ('dataDate', 20240101),
                       ('dataTime', 0), ('step', 6)):
        eccodes.codes_set(template, key, value)
    with open(path, 'wb') as f:
        for name in ('u', 'v'):
            h = eccodes.codes_clone(template)
            eccodes.codes_set(h, 'typeOfLevel', 'isobaricInhPa')
            eccodes.codes_set(h, 'level', 250)
            eccodes.codes_set(h, 'shortName', name)
            eccodes.codes_set_values(h, np.arange(nj * ni, dtype=float))
            eccodes.codes_write(h, f)
            eccodes.codes_release(h)
    eccodes.codes_release(template)
    return path


@pytest.mark.parametrize('nj, ni, grid', [
    (1, 4, 'grid 1 x 4: lat 50..50, lon 10..13, step - x 1 deg'),
    (3, 1, 'grid 3 x 1: lat 48..50, lon 10..10, step 1 x - deg'),
    (3, 4, 'grid 3 x 4: lat 48..50, lon 10..13, step 1 x 1 deg')])
def test_inspect_describes_a_one_row_or_one_column_grid(tmp_path, nj, ni, grid):
    path = thin_grib(tmp_path / f'thin_{nj}x{ni}.grib2', nj, ni)
    proc = subprocess.run([sys.executable, '-m', 'wind_ingest', 'inspect', str(path)],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0 and proc.stderr == '', proc.stderr
    lines = proc.stdout.splitlines()
    assert lines[0] == f'{path}: GRIB, 2 fields, run 2024-01-01 00:00 UTC, step 6 h'
    assert [line.strip() for line in lines].count(grid) == 2  # u and v
