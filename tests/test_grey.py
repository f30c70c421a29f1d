import numpy as np
import pytest

from grey_quant import QuantError, grey_interval, hull_interval, quantify
from tests.conftest import random_ensemble


def test_hand_worked_example():
    # x sorted: 1 2 3 4 10; x1 = 1 3 6 10 20; mean 4; Delta(k) = 4k - x1(k) = 3 5 6 6 0;
    # Delta_max = 6; s = 2.5 * 6 / 5 = 3; interval [1, 7].
    lo, hi = grey_interval(np.array([10.0, 3.0, 1.0, 4.0, 2.0]))
    assert (lo, hi) == (1.0, 7.0)


def test_coefficient_scales_half_width():
    x = np.array([1.0, 2.0, 3.0, 4.0, 10.0])
    lo, hi = grey_interval(x, c=5.0)
    assert (lo, hi) == (-2.0, 10.0)


def test_identical_samples_give_a_point():
    lo, hi = grey_interval(np.full(7, 3.25))
    assert lo == hi == 3.25


def reference_grey(x, c):
    """A plain loop over eq. (7) for one node."""
    x0 = sorted(x)
    n = len(x0)
    x1 = np.cumsum(x0)
    delta_max = max(x1[-1] * k / n - x1[k - 1] for k in range(1, n + 1))
    s = c * delta_max / n
    mean = sum(x0) / n
    return mean - s, mean + s


def test_vectorised_equals_per_node_loop(rng):
    samples = rng.normal(5.0, 3.0, (34, 6, 7))
    lo, hi = grey_interval(samples, c=2.5)
    for i in range(6):
        for j in range(7):
            ref = reference_grey(samples[:, i, j], 2.5)
            assert lo[i, j] == pytest.approx(ref[0], rel=1e-12, abs=1e-12)
            assert hi[i, j] == pytest.approx(ref[1], rel=1e-12, abs=1e-12)


def test_grey_is_about_one_sigma_for_normal_samples(rng):
    samples = rng.normal(0.0, 2.0, (20000,))
    lo, hi = grey_interval(samples)
    # Delta_max / n -> sigma / sqrt(2 pi) for a normal law, so s -> 2.5 sigma / 2.507.
    assert (hi - lo) / 2 == pytest.approx(2.0 * 2.5 / np.sqrt(2 * np.pi), rel=0.03)


def test_hull_contains_every_member(rng):
    samples = rng.normal(size=(9, 4, 4))
    lo, hi = hull_interval(samples)
    assert np.all(samples >= lo) and np.all(samples <= hi)
    assert np.all(np.any(samples == lo, axis=0)) and np.all(np.any(samples == hi, axis=0))


def test_quantify_both_components(rng):
    ens = random_ensemble(rng, n_members=6)
    iv = quantify(ens, 'grey', c=2.5)
    lo, hi = grey_interval(ens.north_mps, axis=1)
    np.testing.assert_array_equal(iv.north_lo_mps, lo)
    np.testing.assert_array_equal(iv.north_hi_mps, hi)
    np.testing.assert_allclose(iv.east_mean_mps, ens.east_mps.mean(axis=1))
    assert iv.method == 'grey' and iv.c == 2.5 and iv.n_members == 6
    hull = quantify(ens, 'hull')
    assert hull.c is None
    np.testing.assert_array_equal(hull.east_hi_mps, ens.east_mps.max(axis=1))


@pytest.mark.parametrize(('kwargs', 'match'), [
    ({'method': 'bayes'}, "quantifier 'bayes', expected one of grey, hull"),
    ({'method': 'grey', 'c': 0.0}, 'grey coefficient c=0.0, expected a finite value > 0'),
    ({'method': 'grey', 'c': float('nan')}, 'grey coefficient c=nan'),
], ids=['unknown-method', 'zero-c', 'nan-c'])
def test_bad_settings(rng, kwargs, match):
    with pytest.raises(QuantError, match=match):
        quantify(random_ensemble(rng), **kwargs)
