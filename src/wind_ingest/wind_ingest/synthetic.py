"""A built-in synthetic ensemble: a meandering North Atlantic jet with realistic member spread.

The winds come from a streamfunction, so every member is non-divergent and its wind follows
the jet axis. For latitude phi and longitude lambda (degrees)::

    psi = -U_bg * y - U_jet * w * tanh((phi - phi_c(lambda)) / w) + psi_noise
    phi_c(lambda) = phi_0 + A * sin(2 pi (lambda - lambda_0) / L)
    u = -d psi / dy,   v = d psi / dx      (y = R phi, x = R cos(phi) lambda, metres)

so that the jet has a sech^2 profile of peak ``U_jet`` about its axis. Member 0 is the
control with the nominal parameters; the other members perturb the jet strength, axis
latitude, meander amplitude and phase by Gaussian draws and add a few random large-scale
streamfunction modes, giving a member spread of a few m/s outside the jet and up to about
10 m/s in it (the spread of a 3-5 day ensemble forecast at 250 hPa).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from datetime import UTC, datetime, timedelta

import numpy as np

from wind_ingest.ensemble import WindEnsemble

__all__ = ['SyntheticJet', 'synthetic_ensemble', 'synthetic_series']

EARTH_RADIUS_M = 6_371_000.0


@dataclass(frozen=True)
class SyntheticJet:
    """Parameters of the synthetic ensemble; the defaults give the project's reference case."""

    #: Number of members, control included.
    n_members: int = 34
    #: Seed of the member perturbations.
    seed: int = 2016
    #: Area: southern and northern latitude [deg], western and eastern longitude [deg].
    lat_min_deg: float = 30.0
    lat_max_deg: float = 70.0
    lon_min_deg: float = -90.0
    lon_max_deg: float = 10.0
    #: Grid spacing of the coarse (forecast) grid [deg].
    step_deg: float = 1.0
    #: Uniform westerly background [m/s].
    background_mps: float = 8.0
    #: Peak jet speed of the control [m/s] and its member standard deviation [m/s].
    jet_mps: float = 55.0
    jet_sd_mps: float = 5.0
    #: Jet axis mean latitude [deg] and member standard deviation [deg].
    axis_lat_deg: float = 47.0
    axis_lat_sd_deg: float = 1.5
    #: Jet half-width [deg of latitude].
    width_deg: float = 6.0
    #: Meander amplitude [deg latitude], its sd, wavelength [deg longitude], phase and its sd.
    meander_deg: float = 4.0
    meander_sd_deg: float = 1.0
    wavelength_deg: float = 60.0
    phase_deg: float = -40.0
    phase_sd_deg: float = 4.0
    #: Amplitude of the random large-scale modes added to each perturbed member [m/s].
    noise_mps: float = 3.0


def synthetic_ensemble(params: SyntheticJet = SyntheticJet()) -> WindEnsemble:
    """Build the synthetic ensemble described in the module docstring.

    The same parameters always give the same winds (the perturbations use
    ``numpy.random.default_rng(seed)``).
    """
    lat = _axis(params.lat_min_deg, params.lat_max_deg, params.step_deg)
    lon = _axis(params.lon_min_deg, params.lon_max_deg, params.step_deg)
    rng = np.random.default_rng(params.seed)
    lat2, lon2 = np.meshgrid(lat, lon, indexing='ij')
    east = np.empty((params.n_members, lat.size, lon.size))
    north = np.empty_like(east)
    for m in range(params.n_members):
        draw = rng.standard_normal(4) if m > 0 else np.zeros(4)
        jet = params.jet_mps + params.jet_sd_mps * draw[0]
        axis0 = params.axis_lat_deg + params.axis_lat_sd_deg * draw[1]
        amp = params.meander_deg + params.meander_sd_deg * draw[2]
        phase = params.phase_deg + params.phase_sd_deg * draw[3]
        axis = axis0 + amp * np.sin(2 * np.pi * (lon2 - phase) / params.wavelength_deg)
        # psi in m^2/s: R * (angle in rad) turns degrees into metres.
        deg_m = EARTH_RADIUS_M * np.pi / 180.0
        psi = -params.background_mps * deg_m * lat2
        psi -= jet * params.width_deg * deg_m * np.tanh((lat2 - axis) / params.width_deg)
        if m > 0:
            psi += _noise_modes(rng, lat2, lon2, params.noise_mps, deg_m)
        east[m], north[m] = _winds_from_streamfunction(psi, lat, lon)
    return WindEnsemble.one_step(
        lat, lon, east, north, datetime(2016, 1, 9, tzinfo=UTC), level_pa=25_000.0,
        source=f'synthetic:seed={params.seed}',
        forecast_id=f'synthetic-jet-{params.seed}-{params.n_members}',
        attributes={'model': 'synthetic meandering jet', 'members': params.n_members})


def _axis(first: float, last: float, step: float) -> np.ndarray:
    n = int(round((last - first) / step)) + 1
    return first + step * np.arange(n)


def _noise_modes(rng, lat2, lon2, amp_mps, deg_m, n_modes=4):
    """A sum of random large-scale streamfunction waves (wavelengths 20-60 deg)."""
    psi = np.zeros_like(lat2)
    for _ in range(n_modes):
        wavelength = rng.uniform(20.0, 60.0)
        k = 2 * np.pi / wavelength
        direction = rng.uniform(0, 2 * np.pi)
        phase = rng.uniform(0, 2 * np.pi)
        arg = k * (np.cos(direction) * lon2 + np.sin(direction) * lat2) + phase
        # A wave of streamfunction amplitude a gives winds of about a * k / deg_m.
        psi += amp_mps / np.sqrt(n_modes) * deg_m / k * np.sin(arg)
    return psi


def _winds_from_streamfunction(psi, lat, lon):
    """u = -dpsi/dy, v = dpsi/dx on the lat/lon grid (second-order finite differences)."""
    deg_m = EARTH_RADIUS_M * np.pi / 180.0
    dpsi_dlat, dpsi_dlon = np.gradient(psi, lat, lon)
    coslat = np.cos(np.radians(lat))[:, None]
    return -dpsi_dlat / deg_m, dpsi_dlon / (deg_m * coslat)


#: The synthetic forecast in time: steps [h] and, per hour, the jet's drift east of its
#: meander [deg longitude] and its strengthening [m/s].
SERIES_STEP_H = 3.0
SERIES_DRIFT_DEG_PER_H = 0.8
SERIES_STRENGTHEN_MPS_PER_H = 1.0


def synthetic_series(params: SyntheticJet = SyntheticJet(), n_steps: int = 6,
                     step_h: float = SERIES_STEP_H) -> WindEnsemble:
    """The synthetic ensemble at ``n_steps`` valid times ``step_h`` apart from 2016-01-09
    00 UTC: the same members (seeds), the jet's meander drifting east by
    ``SERIES_DRIFT_DEG_PER_H`` and the jet strengthening by ``SERIES_STRENGTHEN_MPS_PER_H``
    per hour, so a 9-10 h crossing meets really different winds. One step is
    :func:`synthetic_ensemble` itself (same forecast id)."""
    if n_steps < 1 or not step_h > 0:
        raise ValueError(f'n_steps={n_steps}, step_h={step_h}: expected >= 1 and > 0')
    start = datetime(2016, 1, 9, tzinfo=UTC)
    forecast_id = f'synthetic-jet-{params.seed}-{params.n_members}'
    if n_steps > 1:
        forecast_id += f'-{n_steps}x{step_h:g}h'
    steps = []
    for k in range(n_steps):
        hours = k * step_h
        ens = synthetic_ensemble(dataclasses.replace(
            params, phase_deg=params.phase_deg + SERIES_DRIFT_DEG_PER_H * hours,
            jet_mps=params.jet_mps + SERIES_STRENGTHEN_MPS_PER_H * hours))
        steps.append(ens.replace(valid_times=(start + timedelta(hours=hours),),
                                 forecast_id=forecast_id))
    return WindEnsemble.concat(steps)
