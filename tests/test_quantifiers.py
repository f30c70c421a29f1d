"""The quantifier registry (grey_quant.quantify.REGISTRY): everything derives from it.

The method list, the checks and their messages and the parameters with their defaults and
ranges come from the registry; the WindIntervalGrid schema is a static file, pinned here to
it (``method``'s enum, ``c``'s bounds), so a new quantifier that is not added to the schema
fails this test instead of every document that names it.
"""

import dataclasses
import importlib
from types import MappingProxyType

import numpy as np
import pytest

from grey_quant.quantify import (
    DEFAULT_QUANTIFIER,
    GREY_C_DEFAULT,
    GREY_C_RANGE,
    QUANTIFIERS,
    REGISTRY,
    QuantError,
    Quantifier,
    QuantParameter,
    WindIntervals,
    parameter_values,
    quantifier,
    quantifier_help,
    quantifier_parameters,
    quantify,
)
from grey_quant.wire import doc_to_intervals, intervals_to_doc
from msgs_json import decode, encode, schema
from tests.conftest import random_ensemble

GRID_SCHEMA = 'msgs_json/WindIntervalGrid'
#: The module (``grey_quant.quantify`` is also the name of its function, in the package).
qmod = importlib.import_module('grey_quant.quantify')


def test_the_schema_enum_is_the_registry():
    enum = schema(GRID_SCHEMA)['properties']['method']['enum']
    assert enum == list(QUANTIFIERS), (
        f'src/msgs_json/msgs_json/schemas/WindIntervalGrid.schema.json: "method" enum is '
        f'{enum}, the registry names {list(QUANTIFIERS)}: add the new quantifier there')


def test_the_schema_bounds_of_c_are_the_registry_range():
    prop = schema(GRID_SCHEMA)['properties']['c']
    specs = {q.parameter('c') for q in REGISTRY.values()}
    (spec,) = specs - {None}  # one 'c' for every quantifier that has one (checked at import)
    assert (prop['minimum'], prop['maximum']) == spec.range
    assert ('null' in prop['type']) == (None in specs)  # null: a quantifier without c
    assert f'{spec.range[0]:g}..{spec.range[1]:g}' in prop['description']


def test_the_registry_holds_the_paper_methods():
    assert QUANTIFIERS == ('grey', 'hull') and DEFAULT_QUANTIFIER == 'grey'
    assert quantifier('grey').function is qmod.grey_interval
    assert quantifier('hull').function is qmod.hull_interval
    (c,) = quantifier_parameters()
    assert (c.name, c.default, c.range) == ('c', GREY_C_DEFAULT, GREY_C_RANGE)
    assert quantifier('hull').parameters == ()
    assert quantifier_help().startswith('grey: the grey interval of eq. (7)')
    assert '; hull: the min/max hull' in quantifier_help()


@pytest.mark.parametrize('name', QUANTIFIERS)
def test_every_quantifier_quantifies_and_crosses_the_wire(rng, name):
    ens = random_ensemble(rng, n_members=7)
    iv = quantify(ens, name)
    q = quantifier(name)
    assert iv.method == name
    assert iv.c == (None if q.parameter('c') is None else q.parameter('c').default)
    for comp in ('east', 'north'):
        lo, hi = getattr(iv, f'{comp}_lo_mps'), getattr(iv, f'{comp}_hi_mps')
        expected = q.function(getattr(ens, f'{comp}_mps'), axis=1, **parameter_values(name))
        np.testing.assert_array_equal(lo, expected[0])
        np.testing.assert_array_equal(hi, expected[1])
        assert np.all(lo <= getattr(iv, f'{comp}_mean_mps') + 1e-9)
    back = doc_to_intervals(decode(encode(intervals_to_doc(iv)), GRID_SCHEMA))
    assert (back.method, back.c) == (iv.method, iv.c)


def test_parameters_default_and_other_methods_parameters_are_ignored():
    assert parameter_values('grey') == {'c': GREY_C_DEFAULT}
    assert parameter_values('grey', c=None) == {'c': GREY_C_DEFAULT}
    assert parameter_values('grey', c=1.5) == {'c': 1.5}
    assert parameter_values('hull', c=1.5) == {}
    with pytest.raises(QuantError, match=r"unknown quantifier parameter 'q', expected one of c"):
        parameter_values('grey', q=0.5)


UNKNOWN = "unknown quantifier 'bayes', expected one of grey, hull"


def test_an_unknown_quantifier_is_refused_everywhere_with_one_message(rng):
    ens = random_ensemble(rng)
    for call in (lambda: quantifier('bayes'), lambda: quantify(ens, 'bayes'),
                 lambda: parameter_values('bayes'),
                 lambda: dataclasses.replace(quantify(ens, 'hull'), method='bayes')):
        with pytest.raises(QuantError, match=f'^{UNKNOWN}$'):
            call()
    with pytest.raises(QuantError, match=r"^unknown quantifier \['grey'\], expected one of"):
        quantifier(['grey'])


def test_intervals_check_c_against_their_quantifier(rng):
    grey = quantify(random_ensemble(rng), 'grey', 2.5)
    with pytest.raises(QuantError, match=r'^c=2\.5 with the hull, expected None$'):
        dataclasses.replace(grey, method='hull')
    for bad in (None, 20.0, 0.001, float('nan'), True, '2.5'):
        with pytest.raises(QuantError, match=rf'^grey coefficient c={bad!r}, expected '
                                             r'0\.01 <= c <= 10$'):
            dataclasses.replace(grey, c=bad)


def _sigma(samples, axis=0):
    """Mean +- one standard deviation: a quantifier the tests add."""
    x = np.asarray(samples, dtype=np.float64)
    mean, std = x.mean(axis=axis), x.std(axis=axis)
    return mean - std, mean + std


def test_a_new_quantifier_is_one_function_and_one_entry(rng, monkeypatch):
    entry = Quantifier('sigma', _sigma, 'the mean +- one standard deviation')
    monkeypatch.setattr(qmod, 'REGISTRY', MappingProxyType({**REGISTRY, 'sigma': entry}))
    qmod._check_registry()
    ens = random_ensemble(rng, n_members=9)
    iv = quantify(ens, 'sigma', 2.5)  # c belongs to grey: ignored
    assert (iv.method, iv.c) == ('sigma', None)
    np.testing.assert_allclose(iv.east_hi_mps - iv.east_mean_mps, ens.east_mps.std(axis=1))
    assert dataclasses.replace(iv).validate() is not None
    assert quantifier_help().endswith('; sigma: the mean +- one standard deviation')
    with pytest.raises(QuantError, match="expected one of grey, hull, sigma$"):
        quantify(ens, 'bayes')


@pytest.mark.parametrize(('entry', 'match'), [
    (Quantifier('odd', _sigma, '', (QuantParameter('q', 0.5, (0.0, 1.0), 'Quantile.'),)),
     "parameter 'q' is not one a WindIntervals records"),
    (Quantifier('odd', _sigma, '', (QuantParameter('c', 20.0, (0.0, 10.0), 'C.'),)),
     r'default c=20\.0, expected 0 <= c <= 10'),
    (Quantifier('odd', _sigma, '', (QuantParameter('c', 1.0, (0.0, 10.0), 'C.'),)),
     "parameter 'c' differs from another quantifier's"),
    (Quantifier('other-name', _sigma, ''), "registered as 'other-name'"),
], ids=['unrecorded-parameter', 'default-outside-range', 'conflicting-c', 'misnamed'])
def test_a_registry_the_pipeline_cannot_follow_is_refused(monkeypatch, entry, match):
    monkeypatch.setattr(qmod, 'REGISTRY', MappingProxyType({**REGISTRY, 'odd': entry}))
    with pytest.raises(ValueError, match=match):
        qmod._check_registry()


def test_intervals_built_by_hand_name_a_registered_quantifier():
    ones = np.ones((1, 3, 4))
    lat, lon = np.linspace(40.0, 42.0, 3), np.linspace(-10.0, -7.0, 4)
    iv = WindIntervals(lat, lon, ones, ones, ones, ones, ones, ones, 'hull', None, 3)
    assert iv.method in QUANTIFIERS
