import netCDF4
import numpy as np
import pytest

from wind_ingest import (
    EnsembleError,
    ForecastFileError,
    SyntheticJet,
    WindEnsemble,
    read_netcdf,
    synthetic_ensemble,
    write_netcdf,
)
from wind_ingest.units import MPS_PER_KT


def write_raw(path, u, v, lat, lon, dims=('member', 'latitude', 'longitude'), units='m s-1',
              names=('u', 'v'), standard_names=None, fill=None):
    with netCDF4.Dataset(path, 'w') as ds:
        sizes = dict(zip(dims, u.shape, strict=True))
        for d, n in sizes.items():
            ds.createDimension(d, n)
        for d in dims:
            if d.startswith(('lat', 'lon')):
                var = ds.createVariable(d, 'f8', (d,))
                var[:] = lat if d.startswith('lat') else lon
        for i, (name, data) in enumerate(zip(names, (u, v), strict=True)):
            var = ds.createVariable(name, 'f4', dims, fill_value=fill)
            var.units = units
            if standard_names:
                var.standard_name = standard_names[i]
            var[:] = data


def test_round_trip(tmp_path):
    ens = synthetic_ensemble(SyntheticJet(n_members=3))
    write_netcdf(ens, tmp_path / 'e.nc')
    back = read_netcdf(tmp_path / 'e.nc')
    np.testing.assert_allclose(back.east_mps, ens.east_mps, atol=1e-5)  # stored as float32
    np.testing.assert_allclose(back.north_mps, ens.north_mps, atol=1e-5)
    np.testing.assert_array_equal(back.lat_deg, ens.lat_deg)
    assert back.valid_times == ens.valid_times
    assert back.level_pa == ens.level_pa
    assert back.forecast_id == ens.forecast_id


def test_cf_names_descending_latitudes_and_knots(tmp_path, rng):
    u = rng.normal(size=(2, 3, 4)).astype(np.float32)
    v = rng.normal(size=(2, 3, 4)).astype(np.float32)
    write_raw(tmp_path / 'cf.nc', u, v, [50.0, 49.0, 48.0], [0.0, 1.0, 2.0, 3.0],
              dims=('number', 'lat', 'lon'), units='knots', names=('uwind', 'vwind'),
              standard_names=('eastward_wind', 'northward_wind'))
    ens = read_netcdf(tmp_path / 'cf.nc')
    np.testing.assert_array_equal(ens.lat_deg, [48.0, 49.0, 50.0])
    np.testing.assert_allclose(ens.east_mps, u[None, :, ::-1] * MPS_PER_KT, rtol=1e-6)
    np.testing.assert_allclose(ens.north_mps, v[None, :, ::-1] * MPS_PER_KT, rtol=1e-6)


def test_dimension_order_and_singleton_time(tmp_path, rng):
    u = rng.normal(size=(1, 3, 4, 2)).astype(np.float32)  # time, lat, lon, member
    write_raw(tmp_path / 'o.nc', u, u, [10.0, 11.0, 12.0], [5.0, 6.0, 7.0, 8.0],
              dims=('time', 'latitude', 'longitude', 'member'))
    ens = read_netcdf(tmp_path / 'o.nc')
    assert ens.shape == (1, 2, 3, 4)
    np.testing.assert_allclose(ens.east_mps[0, 1], u[0, :, :, 1])


@pytest.mark.parametrize(('case', 'match'), [
    ('no-winds', 'no eastward wind variable'),
    ('bad-units', "has units 'furlongs', expected m/s"),
    ('missing', 'has 1 missing values'),
    ('not-netcdf', 'cannot open as NetCDF'),
    ('absent', 'cannot open as NetCDF'),
    ('nan', 'non-finite values, first at step 0, member 0, lat 10, lon 6'),
], ids=lambda x: x)
def test_bad_files_name_the_file_and_problem(tmp_path, case, match):
    path = tmp_path / f'{case}.nc'
    u = np.ones((2, 3, 4), np.float32)
    lat, lon = [10.0, 11.0, 12.0], [5.0, 6.0, 7.0, 8.0]
    if case == 'no-winds':
        write_raw(path, u, u, lat, lon, names=('t', 'q'))
    elif case == 'bad-units':
        write_raw(path, u, u, lat, lon, units='furlongs')
    elif case == 'missing':
        u[1, 2, 3] = -999.0
        write_raw(path, u, u, lat, lon, fill=-999.0)
    elif case == 'not-netcdf':
        path.write_bytes(b'GRIB not really')
    elif case == 'nan':
        u[0, 0, 1] = np.nan
        write_raw(path, u, u, lat, lon)
    with pytest.raises(ForecastFileError, match=match) as info:
        read_netcdf(path)
    assert str(path) in str(info.value)


@pytest.mark.parametrize(('kwargs', 'match'), [
    ({'east_mps': np.ones((1, 2, 3, 5))},
     r'east_mps.shape=\(1, 2, 3, 5\), must be \(n_steps, n_members, 3, 4\)'),
    ({'east_mps': np.ones((2, 3, 4))},  # one step's winds without the step axis
     r'east_mps.shape=\(2, 3, 4\), must be \(n_steps, n_members, 3, 4\)'),
    ({'east_mps': np.ones((1, 0, 3, 4))}, 'no steps or no members'),
    ({'east_mps': np.ones((0, 2, 3, 4))}, 'no steps or no members'),
    ({'lat_deg': [10.0, 12.0, 11.0]}, 'strictly increasing'),
    ({'lat_deg': [10.0, 11.0, 13.0]}, 'evenly spaced'),
    ({'lat_deg': [10.0]}, 'expected at least 2 values'),
    ({'east_mps': np.full((1, 2, 3, 4), 300.0)}, 'reaches 300.0 m/s, expected at most 200'),
], ids=['shape', 'no-step-axis', 'empty', 'no-steps', 'unsorted', 'uneven', 'one-row',
        'absurd-speed'])
def test_bad_ensembles(kwargs, match):
    args = {'lat_deg': [10.0, 11.0, 12.0], 'lon_deg': [5.0, 6.0, 7.0, 8.0],
            'east_mps': np.ones((1, 2, 3, 4)), 'north_mps': np.ones((1, 2, 3, 4))}
    args.update(kwargs)
    if 'east_mps' in kwargs and kwargs['east_mps'].size == 0:
        args['north_mps'] = kwargs['east_mps']
    with pytest.raises(EnsembleError, match=match):
        WindEnsemble(**args)


def test_synthetic_is_seeded_and_realistic():
    a, b = synthetic_ensemble(), synthetic_ensemble()
    np.testing.assert_array_equal(a.east_mps, b.east_mps)
    c = synthetic_ensemble(SyntheticJet(seed=7))
    assert not np.array_equal(a.east_mps, c.east_mps)
    assert a.shape == (1, 34, 41, 101)
    speed = np.hypot(a.east_mps, a.north_mps)
    assert 50 < speed.max() < 110  # a strong winter jet at 250 hPa
    spread = a.east_mps.std(axis=1)  # across the members
    assert 2 < spread.mean() < 10 and spread.max() < 20
    # Non-divergent by construction: the divergence is small against the vorticity.
    r = 6_371_000.0 * np.pi / 180
    coslat = np.cos(np.radians(a.lat_deg))[:, None]
    du_dlon = np.gradient(a.east_mps[0, 0], a.lon_deg, axis=1)
    dvcos_dlat = np.gradient(a.north_mps[0, 0] * coslat, a.lat_deg, axis=0)
    div = (du_dlon + dvcos_dlat) / (r * coslat)
    dv_dlon = np.gradient(a.north_mps[0, 0], a.lon_deg, axis=1)
    ducos_dlat = np.gradient(a.east_mps[0, 0] * coslat, a.lat_deg, axis=0)
    vort = (dv_dlon - ducos_dlat) / (r * coslat)
    assert np.abs(div[2:-2, 2:-2]).mean() < 0.1 * np.abs(vort[2:-2, 2:-2]).mean()


def test_several_netcdf_files_stack_their_members(tmp_path):
    from wind_ingest import ForecastFileError, load_forecast

    ens = synthetic_ensemble(SyntheticJet(n_members=5))
    write_netcdf(ens.select([0, 1]), tmp_path / 'a.nc')
    write_netcdf(ens.select([2, 3, 4]), tmp_path / 'b.nc')
    both = load_forecast([tmp_path / 'a.nc', tmp_path / 'b.nc'])
    assert both.n_members == 5
    np.testing.assert_allclose(both.east_mps, ens.east_mps, atol=1e-5)
    other = synthetic_ensemble(SyntheticJet(n_members=1, lat_max_deg=60.0))
    write_netcdf(other, tmp_path / 'c.nc')
    with pytest.raises(ForecastFileError, match='c.nc: grid differs from'):
        load_forecast([tmp_path / 'a.nc', tmp_path / 'c.nc'])
