"""The forecast's air temperature (issue 23, item 1): an optional field of the ensemble that
every step, member and grid operation carries, and the members' mean in the intervals."""

from datetime import UTC, datetime, timedelta

import numpy as np
import pytest

from grey_quant import QuantError, WindIntervals, quantify
from wind_ingest import EnsembleError, WindEnsemble
from wind_ingest.grids import Area, crop, resample

LAT = np.arange(40.0, 44.0 + 1e-9, 1.0)  # 5 rows
LON = np.arange(-10.0, -4.0 + 1e-9, 2.0)  # 4 columns
T0 = datetime(2016, 1, 9, tzinfo=UTC)
TIMES = (T0, T0 + timedelta(hours=6), T0 + timedelta(hours=12))
#: Each member's temperature offset from the field [K]: their mean is (0 + 6 + 18) / 3 = 8.
MEMBER_OFFSET_K = np.array([0.0, 6.0, 18.0])


def field_k(lat, lon, step):
    """A temperature linear in latitude and longitude, colder at each step [K]: 250 K at
    (40 N, 10 W) at step 0, -1 K per degree north, +0.5 K per degree east, -2 K per step."""
    return 250.0 - (lat[:, None] - 40.0) + 0.5 * (lon[None, :] + 10.0) - 2.0 * step


def ensemble(with_temperature=True):
    shape = (len(TIMES), MEMBER_OFFSET_K.size, LAT.size, LON.size)
    rng = np.random.default_rng(23)
    east = rng.normal(20.0, 5.0, shape)
    north = rng.normal(0.0, 5.0, shape)
    temperature = None
    if with_temperature:
        temperature = np.stack([np.stack([field_k(LAT, LON, k) + dt for dt in MEMBER_OFFSET_K])
                                for k in range(len(TIMES))])
    return WindEnsemble(LAT, LON, east, north, TIMES, level_pa=25000.0,
                        temperature_k=temperature)


def test_temperature_is_optional_and_read_only():
    assert ensemble(False).temperature_k is None and not ensemble(False).has_temperature
    e = ensemble()
    assert e.has_temperature and e.temperature_k.dtype == np.float64
    assert e.temperature_k.shape == e.shape
    assert not e.temperature_k.flags.writeable


def test_steps_and_members_carry_the_temperature():
    e = ensemble()
    for k in range(e.n_steps):
        step = e.step(k)
        assert step.n_steps == 1
        np.testing.assert_array_equal(step.temperature_k[0, 0], field_k(LAT, LON, k))
        np.testing.assert_array_equal(e.at(TIMES[k]).temperature_k, step.temperature_k)
    joined = WindEnsemble.concat(list(e.steps))
    np.testing.assert_array_equal(joined.temperature_k, e.temperature_k)
    picked = e.select([2, 0])
    np.testing.assert_array_equal(picked.temperature_k[1, 0], field_k(LAT, LON, 1) + 18.0)
    np.testing.assert_array_equal(picked.temperature_k[1, 1], field_k(LAT, LON, 1))
    mean = e.mean()
    assert mean.temperature_k.shape == (3, 1, LAT.size, LON.size)
    np.testing.assert_allclose(mean.temperature_k[:, 0], [field_k(LAT, LON, k) + 8.0
                                                         for k in range(3)], atol=1e-12)
    np.testing.assert_array_equal(e.step_field('temperature_k', 2), e.temperature_k[2])
    with pytest.raises(EnsembleError, match='temperature_k is absent'):
        ensemble(False).step_field('temperature_k', 0)


def test_a_crop_and_a_resampling_carry_the_temperature():
    e = ensemble()
    cut = crop(e, Area(41.0, 43.0, -8.0, -6.0))
    np.testing.assert_array_equal(cut.lat_deg, [41.0, 42.0, 43.0])
    np.testing.assert_array_equal(cut.temperature_k[1, 2], field_k(cut.lat_deg, cut.lon_deg, 1)
                                  + 18.0)
    # Bilinear resampling is exact on a field linear in latitude and longitude.
    fine = resample(e, 0.5)
    assert fine.temperature_k.shape == fine.shape
    np.testing.assert_allclose(fine.temperature_k[0, 1], field_k(fine.lat_deg, fine.lon_deg, 0)
                               + 6.0, atol=1e-9)


def test_steps_join_only_with_all_or_none_having_temperature():
    a = ensemble().step(0)
    b = ensemble(False).step(1)
    with pytest.raises(EnsembleError, match='step 0 has temperature_k, step 1 has none'):
        WindEnsemble.concat([a, b])
    with pytest.raises(EnsembleError, match='step 1 has temperature_k, step 0 has none'):
        WindEnsemble.concat([ensemble(False).step(0), ensemble().step(1)])


@pytest.mark.parametrize('bad, match', [
    (lambda t: t[:, :2], r'temperature_k.shape=\(3, 2, 5, 4\), must be the winds\' '
                         r'\(3, 3, 5, 4\)'),
    (lambda t: np.where(t > 0, np.nan, t)[:1].repeat(3, 0), 'temperature_k has 180 non-finite'),
    # coldest: 44 N (-4 K), 10 W (0), step 2 (-4 K), member 0: 242 K = -31.15 C
    (lambda t: t - 273.15, r'temperature_k reaches -31\.[12] K, expected 150..350 K '
                           r'\(Celsius\?\): 180 values outside, first at step 0, member 0, '
                           r'lat 40, lon -10'),
    # warmest: 40 N (0), 4 W (+3 K), step 0, member 2 (+18 K): 271 K
    (lambda t: t + 200.0, 'temperature_k reaches 471.0 K'),
    (lambda t: 'warm', 'temperature_k is not a numeric array'),
], ids=['shape', 'nan', 'celsius', 'too-hot', 'text'])
def test_bad_temperatures_are_refused_in_one_line(bad, match):
    e = ensemble()
    with pytest.raises(EnsembleError, match=match) as info:
        e.replace(temperature_k=bad(np.array(e.temperature_k)))
    assert '\n' not in str(info.value)


def test_the_intervals_carry_the_members_mean_temperature():
    e = ensemble()
    iv = quantify(e, 'grey', 2.5)
    assert iv.temperature_k.shape == (3, LAT.size, LON.size)
    for k in range(3):  # the mean of 0, 6 and 18 K above the field is 8 K above it
        np.testing.assert_allclose(iv.temperature_k[k], field_k(LAT, LON, k) + 8.0,
                                   atol=1e-12)
        np.testing.assert_array_equal(iv.step(k).temperature_k, iv.temperature_k[k:k + 1])
    np.testing.assert_array_equal(WindIntervals.concat(list(iv.steps)).temperature_k,
                                  iv.temperature_k)
    assert quantify(ensemble(False), 'hull').temperature_k is None
    # the winds' intervals are those of the same ensemble without temperature
    np.testing.assert_array_equal(iv.east_hi_mps, quantify(ensemble(False)).east_hi_mps)


def test_intervals_refuse_a_bad_temperature():
    iv = quantify(ensemble())
    with pytest.raises(QuantError, match=r'temperature_k.shape=\(3, 5\), must be the winds\' '
                                         r'\(3, 5, 4\)'):
        iv.replace(temperature_k=iv.temperature_k[:, :, 0])
    with pytest.raises(QuantError, match='temperature_k reaches 100.0 K'):
        iv.replace(temperature_k=np.full_like(iv.temperature_k, 100.0))
