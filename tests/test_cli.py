"""The command line: version, argument checks before any work, help texts."""

from __future__ import annotations

import importlib.metadata

import pytest

from redres.cli import main


def test_version_is_the_installed_distribution_s(capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["--version"])
    assert exit_info.value.code == 0
    assert capsys.readouterr().out.strip() == f"redres {importlib.metadata.version('redres')}"
