"""The decoders of GRIB values (wind_ingest.backends.grib_values): the crop decoder and
gribberish give ecCodes' values to the packing precision, and ecCodes takes what they cannot.

The reference is ecCodes' own decoding of every value (``codes_get_values``), each node placed
by ecCodes' own coordinates (``latitudes``, ``longitudes``), not by the reader's axes; the
tolerance is half the packing step of each message, ``0.5 * 2**E * 10**-D`` from its own
``binaryScaleFactor`` and ``decimalScaleFactor``.
"""

from pathlib import Path

import eccodes
import numpy as np
import pytest

from wind_ingest import Area, ForecastFileError
from wind_ingest.backends import grib_values
from wind_ingest.backends.grib import read_grib_steps
from wind_ingest.backends.grib_messages import _Decoder

DATA = Path(__file__).parent / 'data'
FILES = sorted(DATA.glob('*.grib*'))
SHARED = sorted(Path('/work/shared/data').glob('*.grib*'))
#: Areas inside every committed file (the ECMWF ones cover 20-65 N, 50 W-20 E and 25-75 N,
#: 60 W-60 E; GFS is global), one of them across 0 deg.
AREAS = (None, Area(30.0, 60.0, -40.0, 10.0), Area(35.0, 50.0, 0.5, 15.0))
WANTED = {'u', 'v', 'z', 'gh'}


def half_step(h) -> float:
    """Half the packing step of the message ``h``, from its own scale factors."""
    return 0.5 * 2.0 ** eccodes.codes_get(h, 'binaryScaleFactor') \
        * 10.0 ** -eccodes.codes_get(h, 'decimalScaleFactor')


def _node_keys(lat, lon) -> np.ndarray:
    """One integer per node, from its coordinates to 0.001 deg (longitudes modulo 360)."""
    lat_mdeg = np.rint(np.asarray(lat) * 1e3).astype(np.int64)
    lon_mdeg = np.rint(np.mod(lon, 360.0) * 1e3).astype(np.int64) % 360000
    return lat_mdeg * 1_000_000 + lon_mdeg


def reference(h, lat, lon) -> np.ndarray:
    """ecCodes' values of every node of ``h`` at the nodes (lat x lon), found by ecCodes'
    coordinates of each node (missing values NaN)."""
    values = eccodes.codes_get_values(h)
    if eccodes.codes_get(h, 'bitmapPresent'):
        values = np.where(values == eccodes.codes_get(h, 'missingValue'), np.nan, values)
    keys = _node_keys(eccodes.codes_get_array(h, 'latitudes'),
                      eccodes.codes_get_array(h, 'longitudes'))
    order = np.argsort(keys)
    wanted = _node_keys(*np.meshgrid(lat, lon, indexing='ij'))
    at = np.searchsorted(keys, wanted, sorter=order)
    found = order[np.minimum(at, keys.size - 1)]
    assert np.array_equal(keys[found], wanted)  # every node the reader gave is one of ecCodes'
    return values[found]


def decode_all(path, area, mode):
    """Every decoded field of ``path`` (``_Decoder`` in this process) with ecCodes' reference
    values and half step: [(values, reference, half step, decoder, packing, edition)]."""
    eccodes.codes_grib_multi_support_on()
    out = []
    decoder = _Decoder(eccodes, str(path), WANTED, None, area, 0, mode=mode)
    with open(path, 'rb') as f:
        decoder.fd = f.fileno()
        index = 0
        while (h := eccodes.codes_grib_new_from_file(f)) is not None:
            index += 1
            try:
                info = decoder.fields(h, index)
                if 'values' in info:
                    out.append((info['values'], reference(h, info['lat'], info['lon']),
                                half_step(h), decoder.decoded[index],
                                eccodes.codes_get(h, 'packingType'),
                                eccodes.codes_get(h, 'edition')))
            finally:
                eccodes.codes_release(h)
    return out


def assert_equal_to_packing(values, want, half):
    assert values.shape == want.shape
    assert np.array_equal(np.isnan(values), np.isnan(want))
    assert np.nanmax(np.abs(values - want), initial=0.0) <= half


@pytest.mark.parametrize('path', FILES + SHARED, ids=lambda p: p.name)
@pytest.mark.parametrize('area', AREAS, ids=('whole', 'across-0', 'east'))
@pytest.mark.parametrize('mode', ('auto', 'gribberish'))
def test_every_committed_file_equals_eccodes_to_the_packing_precision(path, area, mode):
    fields = decode_all(path, area, mode)
    assert fields
    for values, want, half, used, packing, _ in fields:
        assert_equal_to_packing(values, want, half)
        if mode == 'auto':  # simple packing cropped: the crop decoder; else ecCodes
            assert used == ('crop' if packing == 'grid_simple' and area is not None
                            else 'eccodes'), (packing, used)
    used = {f[3] for f in fields}
    if mode == 'gribberish':
        assert 'gribberish' in used
        if path.name.startswith('gfs_'):  # the NCEP u+v message holds 2 fields: ecCodes'
            assert 'eccodes' in used


def global_file(tmp_path, bits, edition=2, south_first=False, packing='grid_simple',
                decimal=None, missing=False):
    """A global 2.5 deg field (73 x 144, longitudes 0..357.5) packed by ecCodes."""
    ni, nj = 144, 73
    lat = np.linspace(-90.0, 90.0, nj) if south_first else np.linspace(90.0, -90.0, nj)
    lon = np.arange(ni) * 2.5
    rng = np.random.default_rng(bits)
    values = 30.0 * np.cos(np.radians(lat))[:, None] * np.sin(np.radians(lon))[None, :] \
        + rng.normal(0.0, 3.0, (nj, ni)) + 250.0
    h = eccodes.codes_grib_new_from_samples(f'regular_ll_pl_grib{edition}')
    for key, value in (('Ni', ni), ('Nj', nj),
                       ('latitudeOfFirstGridPointInDegrees', lat[0]),
                       ('latitudeOfLastGridPointInDegrees', lat[-1]),
                       ('longitudeOfFirstGridPointInDegrees', 0.0),
                       ('longitudeOfLastGridPointInDegrees', 357.5),
                       ('iDirectionIncrementInDegrees', 2.5),
                       ('jDirectionIncrementInDegrees', 2.5),
                       ('jScansPositively', int(south_first)),
                       ('shortName', 'u'), ('level', 250), ('packingType', packing)):
        eccodes.codes_set(h, key, value)
    if decimal is None:
        eccodes.codes_set(h, 'bitsPerValue', bits)
    else:
        eccodes.codes_set(h, 'decimalPrecision', decimal)
    if missing:
        eccodes.codes_set(h, 'bitmapPresent', 1)
        values[10:20, 5:50] = 9999.0
    eccodes.codes_set_double_array(h, 'values', values.ravel())
    path = tmp_path / f'global_{bits}_{edition}_{packing}.grib'
    with open(path, 'wb') as f:
        eccodes.codes_write(h, f)
    eccodes.codes_release(h)
    return path


@pytest.mark.parametrize(('bits', 'edition', 'south_first', 'decimal'), [
    (1, 2, False, None), (7, 2, False, None), (8, 2, True, None), (12, 2, True, None),
    (16, 2, False, None), (24, 2, False, None), (31, 2, True, None), (32, 2, False, None),
    (12, 1, False, None), (16, 1, True, None), (0, 2, False, 2), (0, 1, False, 1)])
@pytest.mark.parametrize('area', [Area(30.0, 60.0, -40.0, 10.0), Area(-20.0, 20.0, 170.0, 190.0),
                                  Area(-90.0, 90.0, -180.0, 177.5)],
                         ids=('across-0', 'antimeridian', 'whole'))
def test_crop_decoder_equals_eccodes_at_every_width(tmp_path, bits, edition, south_first,
                                                    decimal, area):
    path = global_file(tmp_path, bits, edition, south_first, decimal=decimal)
    with open(path, 'rb') as f:  # the file packs as asked
        h = eccodes.codes_grib_new_from_file(f)
        assert eccodes.codes_get(h, 'decimalScaleFactor' if decimal else 'bitsPerValue') \
            == (decimal or bits)
        eccodes.codes_release(h)
    (values, want, half, used, _, _), = decode_all(path, area, 'auto')
    assert used == 'crop'
    assert_equal_to_packing(values, want, half)


def test_gribberish_decodes_png_in_auto_mode(tmp_path):
    path = global_file(tmp_path, 16, packing='grid_png')
    (values, want, half, used, packing, _), = decode_all(path, Area(30.0, 60.0, -40.0, 10.0),
                                                         'auto')
    assert (packing, used) == ('grid_png', 'gribberish')
    assert_equal_to_packing(values, want, half)


@pytest.mark.parametrize('mode', ('auto', 'gribberish'))
def test_a_packing_gribberish_cannot_read_falls_back_to_eccodes(tmp_path, monkeypatch, mode):
    """grid_ieee (IEEE floats, template 5.4): gribberish refuses it; even listed among the
    packings it decodes, the value come from ecCodes."""
    import gribberish

    path = global_file(tmp_path, 32, packing='grid_ieee')
    with pytest.raises(Exception, match='unpack the data representation template'):
        gribberish.parse_grib_array(path.read_bytes(), 0)
    monkeypatch.setattr(grib_values, 'GRIBBERISH_PACKINGS', frozenset({'grid_ieee'}))
    (values, want, _, used, packing, _), = decode_all(path, Area(30.0, 60.0, -40.0, 10.0), mode)
    assert (packing, used) == ('grid_ieee', 'eccodes')
    np.testing.assert_array_equal(values, want)  # ecCodes itself, bit for bit


def test_a_field_with_a_bitmap_goes_to_eccodes_and_keeps_its_gaps(tmp_path):
    path = global_file(tmp_path, 16, missing=True)
    (values, want, half, used, _, _), = decode_all(path, Area(-90.0, 90.0, -180.0, 177.5),
                                                   'auto')
    assert used == 'eccodes'
    assert np.isnan(values).sum() == 10 * 45
    assert_equal_to_packing(values, want, half)


def test_eccodes_mode_decodes_everything_with_eccodes():
    for path in FILES:
        assert {f[3] for f in decode_all(path, AREAS[1], 'eccodes')} == {'eccodes'}


@pytest.mark.parametrize('value', ['ecccodes', 'fast', '1'])
def test_a_bad_decoder_name_is_one_line(monkeypatch, value):
    monkeypatch.setenv(grib_values.DECODER_ENV, value)
    with pytest.raises(ForecastFileError) as info:
        read_grib_steps(DATA / 'ecmwf_oper_uv250_20111215T12_4steps.grib', 250,
                        isolated=False)
    assert str(info.value) == (f"WIND_INGEST_GRIB_DECODER={value!r}: expected one of auto, "
                               'eccodes, gribberish')


def test_the_reader_gives_the_same_winds_with_either_decoder(monkeypatch):
    """Through read_grib_steps (in this process, where the environment is read): the winds
    of the default decoder equal ecCodes' to the coarsest packing step of the file."""
    path = DATA / 'ecmwf_oper_uv250_20111215T12_4steps.grib'
    eccodes.codes_grib_multi_support_on()
    halves = []
    with open(path, 'rb') as f:
        while (h := eccodes.codes_grib_new_from_file(f)) is not None:
            halves.append(half_step(h))
            eccodes.codes_release(h)
    steps = {}
    for mode in ('eccodes', 'auto'):
        monkeypatch.setenv(grib_values.DECODER_ENV, mode)
        steps[mode] = read_grib_steps(path, 250, area=Area(30.0, 60.0, -40.0, 10.0),
                                      isolated=False)
    assert len(steps['auto']) == len(steps['eccodes']) == 4
    for a, b in zip(steps['eccodes'], steps['auto'], strict=True):
        assert a.valid_times == b.valid_times
        np.testing.assert_array_equal(a.lat_deg, b.lat_deg)
        np.testing.assert_array_equal(a.lon_deg, b.lon_deg)
        assert np.abs(a.east_mps - b.east_mps).max() <= max(halves)
        assert np.abs(a.north_mps - b.north_mps).max() <= max(halves)


def test_packing_half_step_is_half_of_two_to_e_times_ten_to_minus_d():
    assert grib_values.packing_half_step(-10, 0) == 2.0 ** -11
    assert grib_values.packing_half_step(3, 2) == pytest.approx(0.04)
    assert grib_values.packing_half_step(0, -1) == 5.0


def test_a_message_of_two_fields_is_decoded_by_eccodes(tmp_path):
    """A GRIB2 message holding u and v (as NCEP writes them): every field reports the same
    data offsets, so the crop decoder (which reads the message's first data section) must
    leave both to ecCodes. It read v from u's bytes before: off by up to 38 m/s."""
    ni, nj = 144, 73
    rng = np.random.default_rng(5)
    fields = {'u': rng.normal(10.0, 15.0, (nj, ni)), 'v': rng.normal(-5.0, 25.0, (nj, ni))}
    multi = eccodes.codes_grib_multi_new()
    for name, values in fields.items():
        h = eccodes.codes_grib_new_from_samples('regular_ll_pl_grib2')
        for key, value in (('Ni', ni), ('Nj', nj),
                           ('latitudeOfFirstGridPointInDegrees', 90.0),
                           ('latitudeOfLastGridPointInDegrees', -90.0),
                           ('longitudeOfFirstGridPointInDegrees', 0.0),
                           ('longitudeOfLastGridPointInDegrees', 357.5),
                           ('iDirectionIncrementInDegrees', 2.5),
                           ('jDirectionIncrementInDegrees', 2.5), ('shortName', name),
                           ('level', 250), ('packingType', 'grid_simple'),
                           ('bitsPerValue', 16)):
            eccodes.codes_set(h, key, value)
        eccodes.codes_set_double_array(h, 'values', values.ravel())
        eccodes.codes_grib_multi_append(h, 4, multi)  # both share sections 0..3
        eccodes.codes_release(h)
    path = tmp_path / 'uv_one_message.grib2'
    with open(path, 'wb') as f:
        eccodes.codes_grib_multi_write(multi, f)
    eccodes.codes_grib_multi_release(multi)
    decoded = decode_all(path, Area(20.0, 60.0, 10.0, 50.0), 'auto')
    assert len(decoded) == 2
    for values, want, half, used, _, _ in decoded:
        assert used == 'eccodes'
        assert_equal_to_packing(values, want, half)
    assert not np.allclose(decoded[0][0], decoded[1][0])  # u and v, not one field twice
