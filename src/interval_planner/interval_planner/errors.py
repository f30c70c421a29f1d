"""Exceptions raised by interval_planner."""


class PlannerError(Exception):
    """Root of every error raised by interval_planner."""


class ParameterError(PlannerError, ValueError):
    """A setting or request outside what the planner accepts."""


class UnreachableError(PlannerError):
    """The destination cannot be reached from the origin on the planning graph."""


class FleetError(PlannerError):
    """A flights file or a fleet engine that cannot be used at all (one line, exit 2)."""


class DaskUnavailable(PlannerError):
    """The Dask scheduler cannot be reached or does not answer in time, or the cluster failed
    a job (not the job); the message is one line."""


class FifoError(PlannerError):
    """The winds change too fast in time for the FIFO bound that keeps the sweep exact."""


class PlanTimeout(TimeoutError):
    """No planner, no acknowledgement or no result within the time given (PlanClient)."""
