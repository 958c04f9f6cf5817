"""The standalone page: meshcat's HTML of the scene (and its animation), written atomically.

The page embeds meshcat's JavaScript viewer and every drawing command (no network, no
server, no Python needed to look at it).
"""

from __future__ import annotations

import os
from pathlib import Path

import meshcat

from ..exceptions import RedresError
from ..planning.plan_file import _new_file_beside


def write_html(visualizer: meshcat.Visualizer, path: str | os.PathLike) -> Path:
    """Write the visualizer's current scene as a standalone HTML page; return its path.

    Written atomically (a temporary file beside it, then renamed).

    Raises:
        RedresError: The folder does not exist or cannot be written.
    """
    path = Path(path)
    if not path.parent.is_dir():
        raise RedresError(f"{path}: folder {path.parent} does not exist")
    html = visualizer.static_html().encode("utf-8")
    try:
        descriptor, temporary = _new_file_beside(path)
    except OSError as error:
        raise RedresError(f"{path}: cannot write in folder {path.parent}: {error.strerror}") from None
    try:
        with os.fdopen(descriptor, "wb") as stream:
            stream.write(html)
            stream.flush()
            os.fsync(stream.fileno())
        os.replace(temporary, path)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise
    return path
