"""Forecasts in time on the reading side: several valid times from one GRIB file, from one
file per step and from NetCDF time dimensions; bad series refused in one line; geostrophic
winds derived on the data's full extent before the crop; cyclic global grids cropped across
0 deg."""

from datetime import UTC, datetime
from pathlib import Path

import eccodes
import netCDF4
import numpy as np
import pytest

from wind_ingest import Area, ForecastFileError, WindEnsemble, load_forecast, write_netcdf
from wind_ingest.backends.grib import G0_MPS2, read_grib, scan_grib
from wind_ingest.backends.netcdf import read_netcdf
from wind_ingest.cli import main as inspect_main
from wind_ingest.grids import EARTH_RADIUS_M, OMEGA_RAD_PER_S, crop_indices, geostrophic_crop
from wind_ingest.synthetic import synthetic_ensemble

DATA = Path(__file__).parent / 'data'
UV4 = DATA / 'ecmwf_oper_uv250_20111215T12_4steps.grib'
ENS4 = DATA / 'ecmwf_ens10_z500_20120920T00_4steps.grib'
UV = DATA / 'ecmwf_oper_uv_pl_20111215T12_step12_metview.grib'
ENS = DATA / 'ecmwf_ens51_z500_20120920T00_step96_metview.grib'
GFS = DATA / 'gfs_250hPa_uv_gh.grib2'
UV_TIMES = tuple(datetime(2011, 12, 16, h, tzinfo=UTC) for h in (0, 6, 12, 18))
ENS_TIMES = tuple(datetime(2012, 9, 24, h, tzinfo=UTC) for h in (0, 6, 12, 18))


def messages(path):
    """(step, number, shortName, raw bytes) of every message of a GRIB file."""
    out = []
    with open(path, 'rb') as f:
        while (h := eccodes.codes_grib_new_from_file(f)) is not None:
            out.append((eccodes.codes_get(h, 'step'), eccodes.codes_get(h, 'number'),
                        eccodes.codes_get(h, 'shortName'), eccodes.codes_get_message(h)))
            eccodes.codes_release(h)
    return out


# -- several valid times ---------------------------------------------------------------------

def test_one_grib_file_of_four_steps_is_a_series():
    series = load_forecast(UV4, 250)
    assert series.valid_times == UV_TIMES and series.shape == (4, 1, 67, 161)
    assert [s.attributes['step'] for s in series.steps] == ['12', '18', '24', '30']
    real = read_grib(UV, 250)  # step 0 is the real data, value for value
    np.testing.assert_array_equal(series.steps[0].east_mps, real.east_mps)
    np.testing.assert_array_equal(series.steps[0].north_mps, real.north_mps)
    for k, step in enumerate(series.steps):  # the constructed steps: anomalies x (1 + 0.05 k)
        mean = real.east_mps.mean()
        expected = mean + (1 + 0.05 * k) * (real.east_mps - mean)
        np.testing.assert_allclose(step.east_mps, expected, atol=0.03)  # 12-bit packing
        assert step.lat_deg.shape == (67,) and step.lon_deg.shape == (161,)


def test_load_forecast_returns_every_step_or_takes_one():
    every = load_forecast(ENS4, geostrophic=True)
    assert every.valid_times == ENS_TIMES and every.in_time
    assert every.shape[:2] == (4, 10)
    # The one-step reader still refuses several valid times, naming them.
    with pytest.raises(ForecastFileError) as err:
        read_grib(ENS4, geostrophic=True)
    assert str(err.value) == (
        f'{ENS4}: holds 4 valid times (2012-09-24T00:00Z, 2012-09-24T06:00Z, '
        '2012-09-24T12:00Z, 2012-09-24T18:00Z): choose one with valid_time / --valid-time')
    one = load_forecast(ENS4, geostrophic=True, valid_time='2012-09-24T12:00Z')
    assert one.valid_times == (ENS_TIMES[2],) and one.n_members == 10
    assert one.forecast_id.endswith('+108h:500hPa:geostrophic')
    np.testing.assert_array_equal(one.east_mps, every.at(ENS_TIMES[2]).east_mps)
    np.testing.assert_array_equal(one.north_mps, every.step(2).north_mps)
    naive = datetime(2012, 9, 24, 12)  # noqa: DTZ001 - a naive time is taken as UTC
    same = load_forecast(ENS4, geostrophic=True, valid_time=naive)
    np.testing.assert_array_equal(one.east_mps, same.east_mps)
    series = load_forecast(ENS4, geostrophic=True, valid_time=ENS_TIMES[1])
    assert series.valid_times == (ENS_TIMES[1],)
    with pytest.raises(ForecastFileError, match=r'no step valid at 2012-09-24T07:00Z; valid '
                       r'times are 2012-09-24T00:00Z, .*, 2012-09-24T18:00Z$'):
        load_forecast(ENS4, geostrophic=True, valid_time='2012-09-24T07:00Z')
    with pytest.raises(ForecastFileError, match='expected ISO 8601'):
        load_forecast(ENS4, geostrophic=True, valid_time='tomorrow')
    # A single-time file still reads as before, with or without its valid time.
    assert load_forecast(UV, 250).valid_times == (datetime(2011, 12, 16, 0, tzinfo=UTC),)
    assert load_forecast(UV, 250, valid_time='2011-12-16T00:00Z').shape == (1, 1, 67, 161)


def test_one_file_per_step_in_any_order(tmp_path):
    by_step: dict = {}
    for step, _, _, raw in messages(ENS4):
        by_step.setdefault(step, []).append(raw)
    files = []
    for step in sorted(by_step, reverse=True):  # given latest first
        files.append(tmp_path / f'step{step}.grib')
        files[-1].write_bytes(b''.join(by_step[step]))
    area = Area(30, 60, -40, 10)
    split = load_forecast(files, geostrophic=True, area=area)
    whole = load_forecast(ENS4, geostrophic=True, area=area)
    assert split.valid_times == whole.valid_times == ENS_TIMES
    for a, b in zip(split.steps, whole.steps, strict=True):
        np.testing.assert_array_equal(a.east_mps, b.east_mps)
        np.testing.assert_array_equal(a.north_mps, b.north_mps)


def test_bad_grib_series_are_refused_in_one_line(tmp_path):
    msgs = messages(ENS4)
    twice = tmp_path / 'twice.grib'  # step 102 of member 0 twice
    twice.write_bytes(b''.join(raw for *_, raw in msgs)
                      + next(raw for s, n, _, raw in msgs if s == 102 and n == 0))
    with pytest.raises(ForecastFileError, match=r'twice.grib: member 0 of z at 500 hPa valid '
                       r'2012-09-24T06:00Z appears twice \(a duplicate step\)'):
        load_forecast(twice, geostrophic=True)
    with pytest.raises(ForecastFileError, match='4steps.grib: given twice'):
        load_forecast([ENS4, ENS4], geostrophic=True)
    gap = tmp_path / 'gap.grib'  # member 3 lacks step 108
    gap.write_bytes(b''.join(raw for s, n, _, raw in msgs if (s, n) != (108, 3)))
    with pytest.raises(ForecastFileError, match=r'gap.grib: member 3 of z is missing at valid '
                       r'2012-09-24T12:00Z but present at 2012-09-24T00:00Z'):
        load_forecast(gap, geostrophic=True)
    # Steps on another grid: one step cut from the 0.75 deg file, re-gridded by ecCodes.
    other = tmp_path / 'other_grid.grib'
    parts = []
    for step, _, _, raw in messages(UV4):
        h = eccodes.codes_new_from_message(raw)
        if step == 30:
            values = eccodes.codes_get_double_array(h, 'values').reshape(67, 161)[:, :-1]
            eccodes.codes_set(h, 'Ni', 160)
            eccodes.codes_set(h, 'longitudeOfLastGridPointInDegrees', 59.25)
            eccodes.codes_set_double_array(h, 'values', values.ravel())
        parts.append(eccodes.codes_get_message(h))
        eccodes.codes_release(h)
    other.write_bytes(b''.join(parts))
    with pytest.raises(ForecastFileError, match=r'other_grid.grib: step valid '
                       r'2011-12-16T18:00Z lies on another grid than step 2011-12-16T00:00Z'):
        load_forecast(other, 250)


# -- NetCDF time dimension -------------------------------------------------------------------

def write_timed_netcdf(path, hours, n_members=2, masked_time=False):
    lat, lon = np.arange(40.0, 51.0), np.arange(-20.0, -9.0)
    with netCDF4.Dataset(path, 'w') as ds:
        ds.createDimension('time', len(hours))
        ds.createDimension('member', n_members)
        ds.createDimension('latitude', lat.size)
        ds.createDimension('longitude', lon.size)
        t = ds.createVariable('time', 'f8', ('time',))
        t.units = 'hours since 2016-01-09 00:00:00'
        t[:] = np.ma.masked_array(hours, mask=[masked_time and k == 1 for k in range(len(hours))])
        for name, values in (('latitude', lat), ('longitude', lon)):
            ds.createVariable(name, 'f8', (name,))[:] = values
        grid = np.add.outer(lat, lon)
        for name in ('u', 'v'):
            var = ds.createVariable(name, 'f4', ('time', 'member', 'latitude', 'longitude'))
            var.units = 'm s-1'
            var[:] = np.stack([np.stack([grid * 0.1 + k + m for m in range(n_members)])
                               for k in range(len(hours))])
    return path


def test_netcdf_time_dimension_is_a_series(tmp_path):
    path = write_timed_netcdf(tmp_path / 't.nc', [0, 6, 12, 18])
    series = load_forecast(path, area=Area(42, 48, -18, -12), resample_deg=2.0)
    times = tuple(datetime(2016, 1, 9, h, tzinfo=UTC) for h in (0, 6, 12, 18))
    assert series.valid_times == times
    assert series.shape == (4, 2, 4, 4) and series.step(0).shape == (1, 2, 4, 4)
    np.testing.assert_allclose(series.steps[3].east_mps - series.steps[0].east_mps, 3.0,
                               atol=1e-4)
    every = load_forecast(path)  # every step, uncropped
    assert every.valid_times == times and every.shape == (4, 2, 11, 11)
    with pytest.raises(ForecastFileError, match=r't.nc: holds 4 valid times \(2016-01-09T00:00Z'):
        read_netcdf(path)  # the one-step reader refuses them
    assert read_netcdf(path, valid_time='2016-01-09T06:00Z').valid_times == (datetime(
        2016, 1, 9, 6, tzinfo=UTC),)
    one = load_forecast(path, valid_time='2016-01-09T12:00Z')
    grid = np.add.outer(np.arange(40.0, 51.0), np.arange(-20.0, -9.0))
    assert one.shape == (1, 2, 11, 11)
    np.testing.assert_allclose(one.east_mps[0, 1], grid * 0.1 + 2 + 1, atol=1e-5)
    np.testing.assert_allclose(every.east_mps[:, 1], grid * 0.1 + np.arange(4)[:, None, None]
                               + 1, atol=1e-5)


@pytest.mark.parametrize(('hours', 'masked', 'match'), [
    ([0, 6, 6], False, r'valid time 2016-01-09T06:00Z appears twice in time'),
    ([0, 12, 6], False, r'valid times unsorted in time: 2016-01-09T12:00Z before '
                        r'2016-01-09T06:00Z'),
    ([0, 6, 12], True, r'time has missing valid times'),
], ids=['duplicate', 'unsorted', 'missing'])
def test_bad_netcdf_times(tmp_path, hours, masked, match):
    path = write_timed_netcdf(tmp_path / 'bad.nc', hours, masked_time=masked)
    with pytest.raises(ForecastFileError, match=f'bad.nc: {match}'):
        load_forecast(path)


def test_netcdf_files_one_per_step(tmp_path):
    base = synthetic_ensemble().select([0, 1, 2])
    files = []
    for k, hour in enumerate((12, 0, 6)):  # out of order
        step = WindEnsemble.one_step(base.lat_deg, base.lon_deg, base.east_mps[0] + k,
                                     base.north_mps[0], level_pa=base.level_pa,
                                     valid_time=datetime(2016, 1, 9, hour, tzinfo=UTC))
        files.append(tmp_path / f's{hour}.nc')
        write_netcdf(step, files[-1])
    series = load_forecast(files)
    assert series.valid_times == tuple(datetime(2016, 1, 9, h, tzinfo=UTC) for h in (0, 6, 12))
    np.testing.assert_allclose(series.steps[2].east_mps, base.east_mps, atol=1e-4)
    undated = tmp_path / 'undated.nc'
    write_netcdf(WindEnsemble.one_step(base.lat_deg, base.lon_deg, base.east_mps[0],
                                       base.north_mps[0]), undated)
    with pytest.raises(ForecastFileError, match='undated.nc: has no valid time'):
        load_forecast([*files, undated])


# -- derived fields before the crop; global grids --------------------------------------------

def centred_geostrophic(z, lat, lon, cyclic=False):
    """An independent derivation: centred differences by hand on the whole field, NaN where a
    node lacks a neighbour (wrapping round in longitude on a cyclic grid)."""
    phi, lam = np.radians(lat), np.radians(lon)
    dlam = lam[1] - lam[0]
    dz_dphi = np.full_like(z, np.nan)
    dz_dphi[..., 1:-1, :] = (z[..., 2:, :] - z[..., :-2, :]) / (phi[2:] - phi[:-2])[:, None]
    if cyclic:
        dz_dlam = (np.roll(z, -1, axis=-1) - np.roll(z, 1, axis=-1)) / (2 * dlam)
    else:
        dz_dlam = np.full_like(z, np.nan)
        dz_dlam[..., 1:-1] = (z[..., 2:] - z[..., :-2]) / (2 * dlam)
    f = 2 * OMEGA_RAD_PER_S * np.sin(phi)[:, None]
    with np.errstate(divide='ignore', invalid='ignore'):  # the poles and the equator
        return (-dz_dphi / (EARTH_RADIUS_M * f),
                dz_dlam / (EARTH_RADIUS_M * np.cos(phi)[:, None] * f))


def z_field(path, name, level, scale=1.0):
    fields = [f for f in scan_grib(path, [name], level) if f['shortName'] == name]
    fields.sort(key=lambda f: f['number'])
    lat = fields[0]['lat']
    z = np.stack([f['values'] for f in fields]) * scale
    if lat[0] > lat[-1]:
        lat, z = lat[::-1], z[:, ::-1]
    return z, lat, fields[0]['lon']


@pytest.mark.parametrize('area', [Area(30, 60, -40, 10), Area(21, 64, -49, 19),
                                  Area(20, 65, -50, 20)],
                         ids=['inner', 'one-node-in', 'whole-file'])
def test_geostrophic_crop_equals_the_full_field_derivation(area):
    z, lat, lon = z_field(ENS, 'z', 500)
    east_full, north_full = centred_geostrophic(z, lat, lon)
    ens = load_forecast(ENS, geostrophic=True, area=area)
    rows, cols, _, _ = crop_indices(lat, lon, area)
    want_e, want_n = east_full[:, rows][:, :, cols], north_full[:, rows][:, :, cols]
    assert ens.shape == (1, *want_e.shape)  # one step
    inner = np.isfinite(want_e) & np.isfinite(want_n)  # all but the file's own edges
    if area.lat_min > 20 and area.lon_min > -50:
        assert inner.all()  # the crop's edges are centred
    np.testing.assert_allclose(ens.east_mps[0][inner], want_e[inner], rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(ens.north_mps[0][inner], want_n[inner], rtol=1e-9, atol=1e-9)


def test_geostrophic_across_greenwich_on_a_cyclic_global_grid():
    area = Area(30, 70, -90, 10)  # 0..357.5 file, the area across 0 deg
    z, lat, lon = z_field(GFS, 'gh', 250, G0_MPS2)
    assert lon[0] == 0 and lon[-1] == 357.5
    east_full, north_full = centred_geostrophic(z, lat, lon, cyclic=True)
    ens = load_forecast(GFS, 250, area, geostrophic=True)
    assert ens.lon_deg[0] == -90 and ens.lon_deg[-1] == 10
    cols = np.rint((ens.lon_deg % 360) / 2.5).astype(int)
    rows = np.searchsorted(lat, ens.lat_deg)
    assert ens.n_steps == 1
    np.testing.assert_allclose(ens.east_mps[0], east_full[:, rows][:, :, cols], rtol=1e-9,
                               atol=1e-9)
    np.testing.assert_allclose(ens.north_mps[0], north_full[:, rows][:, :, cols], rtol=1e-9,
                               atol=1e-9)
    # The same wind by the grid function on the uncropped field.
    e, n, la, lo = geostrophic_crop(z, lat, lon, area)
    np.testing.assert_array_equal(la, ens.lat_deg)
    np.testing.assert_array_equal(lo, ens.lon_deg)
    np.testing.assert_allclose(e, ens.east_mps[0], rtol=1e-12)


def test_the_reader_child_sends_only_the_crop():
    area = Area(30, 70, -90, 10)
    fields = [f for f in scan_grib(GFS, ['u', 'v'], 250, area=area) if 'values' in f]
    assert fields and all(f['values'].shape == (17, 41) for f in fields)
    assert fields[0]['lon'][0] == -90 and fields[0]['lon'][-1] == 10
    halo = [f for f in scan_grib(GFS, ['gh'], 250, area=area, halo=1) if 'values' in f]
    assert halo[0]['values'].shape == (19, 43)


def test_inspect_lists_the_steps_and_times(capsys):
    assert inspect_main(['inspect', str(ENS4)]) == 0
    out = capsys.readouterr().out
    assert 'steps 96, 102, 108, 114 h (4 valid times)' in out
    assert 'valid 2012-09-24 00:00, 2012-09-24 06:00, 2012-09-24 12:00, 2012-09-24 18:00' in out
