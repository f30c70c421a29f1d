"""Which paths a running ingest node may open (no rclpy here).

Any peer on the ROS domain can set parameters, so a running node opens only the paths it was
given at start and, when a ``data_dir`` is set, paths that resolve (``..`` and symbolic links
followed) inside it.
"""

from __future__ import annotations

import os
from collections.abc import Collection

__all__ = ['refusal']


def refusal(name: str, path: str, start_paths: Collection[str], data_dir: str | None
            ) -> str | None:
    """Why parameter ``name`` may not name ``path`` at run time (None: it may).

    ``start_paths`` and ``data_dir`` are resolved paths (:func:`os.path.realpath`)."""
    real = os.path.realpath(path)
    if real in start_paths:
        return None
    if data_dir is None:
        return (f'{name} {path!r} refused: data_dir is not set, so a running node opens only '
                'the files given at start')
    if os.path.commonpath([real, data_dir]) != data_dir:
        return (f'{name} {path!r} refused: it is outside data_dir {data_dir!r} (after '
                "resolving '..' and symbolic links)")
    return None
