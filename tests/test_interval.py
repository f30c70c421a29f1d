"""Properties of the trajectory interval."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from grey_quant import WindIntervals, quantify
from interval_planner import Planner, PlannerConfig, WindBound, plan
from tests.conftest import random_ensemble

LAT, LON = np.arange(40.0, 45.0), np.arange(-10.0, -4.0)


def random_intervals(rng):
    shape = (LAT.size, LON.size)
    centre = rng.normal(5.0, 12.0, (2, *shape))
    radius = rng.uniform(0.0, 10.0, (2, *shape))
    lo, hi = centre - radius, centre + radius
    return WindIntervals(LAT, LON, lo[:1], hi[:1], lo[1:], hi[1:], centre[:1], centre[1:],
                         'grey', 2.5, 1)


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), fanout=st.integers(2, 5),
       westbound=st.booleans(), ground_speed=st.sampled_from(['paper', 'triangle']),
       stencil_span=st.sampled_from([1, 3]))
def test_interval_brackets_every_wind_inside_it(seed, fanout, westbound, ground_speed,
                                                stencil_span):  # K >= 2 spans 4 deg
    """Any wind inside the node intervals plans to a time in [T_lo, T_hi], exactly, for
    both ground-speed models and stencils.

    Shortest-path times are monotone in the link times, and every rounding step of the
    kernels is monotone, so no tolerance is needed.
    """
    rng = np.random.default_rng(seed)
    iv = random_intervals(rng)
    config = PlannerConfig(tas_mps=100.0, fanout=fanout, dlat_deg=0.25, dlon_deg=0.5,
                           ground_speed=ground_speed, stencil_span=stencil_span,
                           stencil_slope=2)
    planner = Planner(LAT, LON, config)
    a, b = (float(rng.uniform(40, 44)), -10.0), (float(rng.uniform(40, 44)), -5.0)
    origin, destination = (b, a) if westbound else (a, b)
    result = plan(iv, origin, destination, config, planner=planner)
    assert result.lower.time_s <= result.mean.time_s <= result.upper.time_s
    route = planner.route(origin, destination)
    # Winds drawn inside the intervals, and the corners (all lower / all upper bounds).
    t = rng.uniform(0, 1, (6, 2, LAT.size, LON.size))
    t[0], t[1] = 0.0, 1.0
    east = iv.east_lo_mps[0] + t[:, 0] * (iv.east_hi_mps[0] - iv.east_lo_mps[0])
    north = iv.north_lo_mps[0] + t[:, 1] * (iv.north_hi_mps[0] - iv.north_lo_mps[0])
    bounds = [WindBound.exact(e, n) for n, e in zip(north, east, strict=True)]
    for path in planner.solve(route, bounds):
        assert result.lower.time_s <= path.time_s <= result.upper.time_s


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n_members=st.integers(1, 8))
def test_hull_interval_covers_every_member(seed, n_members):
    rng = np.random.default_rng(seed)
    ens = random_ensemble(rng, n_members=n_members, scale_mps=10.0)
    config = PlannerConfig(tas_mps=120.0, fanout=3, dlat_deg=0.25, dlon_deg=0.5)
    result = plan(quantify(ens, 'hull'), (42, -10), (43, -5), config, ensemble=ens)
    assert result.coverage == (n_members, n_members)


def test_single_member_hull_is_a_point():
    ens = random_ensemble(np.random.default_rng(3), n_members=1)
    config = PlannerConfig(tas_mps=120.0, fanout=3, dlat_deg=0.25, dlon_deg=0.5)
    result = plan(quantify(ens, 'hull'), (42, -10), (43, -5), config, ensemble=ens)
    assert result.lower.time_s == result.upper.time_s == result.members[0].time_s
    np.testing.assert_array_equal(result.lower.rows, result.members[0].rows)


def test_interval_is_not_wider_than_needed():
    """A wider interval gives a wider trajectory interval (monotone in the intervals)."""
    rng = np.random.default_rng(5)
    ens = random_ensemble(rng, n_members=10, scale_mps=6.0)
    config = PlannerConfig(tas_mps=120.0, fanout=3, dlat_deg=0.25, dlon_deg=0.5)
    narrow = plan(quantify(ens, 'grey', c=1.0), (42, -10), (43, -5), config)
    wide = plan(quantify(ens, 'grey', c=3.0), (42, -10), (43, -5), config)
    assert wide.lower.time_s < narrow.lower.time_s < narrow.upper.time_s < wide.upper.time_s
