"""Ensemble wind forecasts in: the WindEnsemble model (with its time axis), file readers and a
synthetic ensemble."""

from wind_ingest.backends.netcdf import read_netcdf
from wind_ingest.backends.netcdf_write import write_netcdf
from wind_ingest.ensemble import WindEnsemble, check_axis
from wind_ingest.errors import EnsembleError, ForecastFileError, IngestError
from wind_ingest.grids import Area, crop, geostrophic_winds, resample
from wind_ingest.load import load_forecast
from wind_ingest.synthetic import SyntheticJet, synthetic_ensemble, synthetic_series

__all__ = [
    'Area', 'EnsembleError', 'ForecastFileError', 'IngestError', 'SyntheticJet',
    'WindEnsemble', 'check_axis', 'crop', 'geostrophic_winds', 'load_forecast', 'read_netcdf',
    'resample', 'synthetic_ensemble', 'synthetic_series', 'write_netcdf',
]
