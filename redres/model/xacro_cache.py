"""Expanded xacro descriptions cached on disk, so that loading a robot does not run xacro each time.

An entry is keyed by the xacro file's content (SHA-256) and its arguments, and records the files
it included with their content hashes: it serves only while all of them are unchanged. Entries
live in ``$REDRES_CACHE_DIR``, else ``$XDG_CACHE_HOME/redres/xacro``, else
``~/.cache/redres/xacro``; each is written atomically (a temporary file, then a rename), and one
that cannot be read (corrupt, or from another version) is expanded and written again. Where no
cache folder can be written, every load expands the file (as without a cache).
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Callable, Mapping
from pathlib import Path

_FORMAT = 1
"""Version of the entry layout; an entry of another version is rebuilt."""


def cache_folder() -> Path:
    """Where the expanded descriptions are kept."""
    if os.environ.get("REDRES_CACHE_DIR"):
        return Path(os.environ["REDRES_CACHE_DIR"])
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "redres" / "xacro"


def _digest(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def _included_unchanged(includes: Mapping[str, str]) -> bool:
    try:
        return all(_digest(Path(name).read_bytes()) == digest for name, digest in includes.items())
    except OSError:
        return False


def cached_expansion(path: Path, args: Mapping[str, str],
                     expand: Callable[[Path, dict[str, str]], tuple[str, list[str]]]) -> str:
    """The URDF text of xacro file ``path`` with ``args``, from the cache or by ``expand``.

    Args:
        expand: Expands ``path`` with ``args``; returns the URDF text and the files it included.
    """
    arguments = {str(k): str(v) for k, v in args.items()}
    key = _digest(json.dumps([_FORMAT, _digest(path.read_bytes()), sorted(arguments.items())]).encode())
    entry = cache_folder() / f"{key}.json"
    try:
        stored = json.loads(entry.read_text())
        if stored["format"] == _FORMAT and _included_unchanged(stored["includes"]):
            return str(stored["urdf"])
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        pass  # no entry, or one that cannot serve: expand again
    text, includes = expand(path, arguments)
    try:
        record = {"format": _FORMAT, "urdf": text,
                  "includes": {str(Path(name).resolve()): _digest(Path(name).read_bytes()) for name in includes}}
        from ..planning.plan_file import write_atomically

        entry.parent.mkdir(parents=True, exist_ok=True)
        write_atomically(entry, lambda stream: stream.write(json.dumps(record).encode()), lambda error: error)
    except OSError:
        pass  # no writable cache folder (or an include vanished): the next load expands again
    return text

