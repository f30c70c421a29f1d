"""Exceptions raised by wind_ingest."""


class IngestError(Exception):
    """Root of every error raised by wind_ingest."""


class EnsembleError(IngestError, ValueError):
    """An ensemble whose arrays or coordinates are not what the model requires."""


class ForecastFileError(IngestError):
    """A forecast file that cannot be read; the message names the file and why."""


class NotAFileError(ForecastFileError):
    """A forecast path that is not a regular file (a directory, FIFO, device or socket)."""


class TruncatedFileError(ForecastFileError):
    """A forecast file shorter than its own header says it is."""


class ReaderFailedError(ForecastFileError):
    """The child process reading a file died (a signal: the C library crashed), exited
    without an answer, or ran past its time limit."""


class FetchError(IngestError):
    """A forecast run that could not be downloaded into the watched directory (bad plan, a
    source that answers an error or stops halfway, fields missing); the message is one line
    naming the run, step and what was received against what was expected."""
