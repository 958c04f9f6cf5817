"""Reading text files (TOML, CSV) with errors that name the file."""

from __future__ import annotations

import sys
from pathlib import Path

from .exceptions import ConfigError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib


def read_text(path: str | Path, kind: str) -> str:
    """The text (UTF-8) of a file.

    Args:
        path: The file.
        kind: What the file is ("task", "config"), for the error message.

    Raises:
        ConfigError: The file is missing, a folder, unreadable, or not UTF-8 text.
    """
    path = Path(path)
    try:
        return path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such {kind} file") from None
    except IsADirectoryError:
        raise ConfigError(f"{path}: is a folder, expected a {kind} file") from None
    except UnicodeDecodeError as error:
        raise ConfigError(f"{path}: not a text file (byte {error.start} is not UTF-8); expected a {kind} "
                          "file") from None
    except OSError as error:
        raise ConfigError(f"{path}: cannot read the {kind} file: {error.strerror or error}") from None


def read_toml(path: str | Path, kind: str) -> dict:
    """The table of a TOML file.

    Raises:
        ConfigError: The file is missing, unreadable, or not valid TOML (with the line).
    """
    try:
        return tomllib.loads(read_text(path, kind))
    except tomllib.TOMLDecodeError as error:
        raise ConfigError(f"{path}: not valid TOML: {error}") from None
