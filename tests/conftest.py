"""Shared fixtures. ROS processes that tests start stay on loopback in their own domain."""

import os

import numpy as np
import pytest

# Forced, not defaulted: tests never talk beyond loopback, whatever the shell has set.
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.pop('ROS_LOCALHOST_ONLY', None)
os.environ.setdefault('ROS_DOMAIN_ID', '77')

from wind_ingest import WindEnsemble  # noqa: E402


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


def random_ensemble(rng, n_members=5, lat=(40.0, 44.0), lon=(-10.0, -5.0), step=1.0,
                    scale_mps=15.0, mean_mps=(10.0, 0.0)) -> WindEnsemble:
    """A small random ensemble on an integer-degree grid."""
    lat_deg = np.arange(lat[0], lat[1] + step / 2, step)
    lon_deg = np.arange(lon[0], lon[1] + step / 2, step)
    shape = (n_members, lat_deg.size, lon_deg.size)
    east = mean_mps[0] + scale_mps * rng.standard_normal(shape)
    north = mean_mps[1] + scale_mps * rng.standard_normal(shape)
    return WindEnsemble(lat_deg, lon_deg, east, north, forecast_id='random')


@pytest.fixture
def ros():
    """An rclpy context, executor and probe node of the test's own (see ros_helpers)."""
    from tests.ros_helpers import RosHarness

    harness = RosHarness()
    yield harness
    harness.close()
