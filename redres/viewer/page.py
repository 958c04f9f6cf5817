"""The standalone page: meshcat's HTML of the scene (and its animation), written atomically.

The page embeds meshcat's JavaScript viewer and every drawing command (no network, no
server, no Python needed to look at it).
"""

from __future__ import annotations

import os
from pathlib import Path

import meshcat

from ..exceptions import ViewerError
from ..planning.plan_file import write_atomically


def write_html(visualizer: meshcat.Visualizer, path: str | os.PathLike) -> Path:
    """Write the visualizer's current scene as a standalone HTML page; return its path.

    Written atomically (a temporary file beside it, then renamed).

    Raises:
        ViewerError: The folder does not exist or cannot be written.
    """
    path = Path(path)
    if not path.parent.is_dir():
        raise ViewerError(f"{path}: folder {path.parent} does not exist")
    html = visualizer.static_html().encode("utf-8")
    write_atomically(path, lambda stream: stream.write(html), lambda error: ViewerError(
        f"{path}: cannot write in folder {path.parent}: {error.strerror}"))
    return path
