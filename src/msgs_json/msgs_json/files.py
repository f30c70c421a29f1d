"""Small state files written whole or not at all (the planner's journal, a verifier's replay
state): a crash mid-write leaves the last complete file."""

from __future__ import annotations

import json
import os
import tempfile
from typing import Any

__all__ = ['write_json_atomically']


def write_json_atomically(path: str | os.PathLike, value: Any, prefix: str,
                          folder_mode: int = 0o777) -> None:
    """Write ``value`` as JSON to ``path``: into a temporary file beside it (``prefix``),
    flushed to disk, then renamed over ``path``. The folder is made (with ``folder_mode``,
    under the umask) if it is missing; on any failure the temporary file is removed."""
    folder = os.path.dirname(os.path.abspath(path))
    os.makedirs(folder, mode=folder_mode, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=prefix, dir=folder)
    try:
        with os.fdopen(fd, 'w', encoding='utf-8') as f:
            json.dump(value, f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
