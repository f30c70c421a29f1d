"""Exceptions raised by wind_ingest."""


class IngestError(Exception):
    """Root of every error raised by wind_ingest."""


class EnsembleError(IngestError, ValueError):
    """An ensemble whose arrays or coordinates are not what the model requires."""


class ForecastFileError(IngestError):
    """A forecast file that cannot be read; the message names the file and why."""
