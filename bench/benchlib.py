"""What the benchmarks share: ``--help`` for those with few options, and the host's CPU steal
(Linux ``/proc``)."""

from __future__ import annotations

import sys


def answer_help(doc: str | None) -> None:
    """With ``-h`` or ``--help`` among the arguments: print the benchmark's docstring (what it
    measures and how it is run) and exit 0, before anything starts."""
    if any(a in ('-h', '--help') for a in sys.argv[1:]):
        print((doc or '').strip())
        raise SystemExit(0)


def cpu_ticks() -> tuple[int, int]:
    """(steal, total) CPU ticks of the machine so far (``/proc/stat``; 0, 0 elsewhere): on a
    virtual machine the host's steal stretches every timing."""
    try:
        with open('/proc/stat') as f:
            fields = [int(v) for v in f.readline().split()[1:]]
    except (OSError, ValueError):
        return 0, 0
    return (fields[7] if len(fields) > 7 else 0), sum(fields[:8])
