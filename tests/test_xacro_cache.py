"""The on-disk cache of expanded xacro descriptions: it serves the same text as xacro, and never a
stale or corrupt entry."""

from __future__ import annotations

from pathlib import Path

import pytest
from xacrodoc import XacroDoc

from redres import bundled_robots
from redres.model.description import expand_xacro
from redres.model.xacro_cache import cache_folder, cached_expansion

MAIN = """<?xml version="1.0"?>
<robot name="cached" xmlns:xacro="http://www.ros.org/wiki/xacro">
  <xacro:arg name="size" default="1"/>
  <xacro:include filename="{folder}/part.xacro"/>
  <link name="base"><visual><geometry><box size="$(arg size) 1 1"/></geometry></visual></link>
  <xacro:part/>
</robot>
"""
PART = """<?xml version="1.0"?>
<robot xmlns:xacro="http://www.ros.org/wiki/xacro">
  <xacro:macro name="part"><link name="{name}"/></xacro:macro>
</robot>
"""


@pytest.fixture
def cache(tmp_path, monkeypatch) -> Path:
    monkeypatch.setenv("REDRES_CACHE_DIR", str(tmp_path / "cache"))
    return tmp_path / "cache"


def _write(folder: Path, part_link: str = "tool") -> Path:
    (folder / "part.xacro").write_text(PART.format(name=part_link))
    (folder / "main.urdf.xacro").write_text(MAIN.format(folder=folder))  # xacrodoc: includes by absolute path
    return folder / "main.urdf.xacro"


def _counting(calls: list[str]):
    """xacro's expansion, counted, with the files it included."""
    from redres.model.description import _run_xacro

    def expand(path, args):
        calls.append(str(path))
        return _run_xacro(path, args)

    return expand


def test_the_cache_serves_xacros_text_and_expands_once(cache, tmp_path) -> None:
    path = bundled_robots()["3prrr"]
    expected = XacroDoc.from_file(str(path), subargs={"variant": "3PRRR"}).to_urdf_string()
    calls: list[str] = []
    assert cached_expansion(path, {"variant": "3PRRR"}, _counting(calls)) == expected
    assert cached_expansion(path, {"variant": "3PRRR"}, _counting(calls)) == expected
    assert len(calls) == 1 and cache_folder() == cache and len(list(cache.glob("*.json"))) == 1
    assert cached_expansion(path, {"variant": "3RRR"}, _counting(calls)) != expected  # other args: another entry
    assert len(calls) == 2


def test_a_changed_file_or_include_is_expanded_again(cache, tmp_path) -> None:
    path = _write(tmp_path)
    calls: list[str] = []
    first = cached_expansion(path, {"size": "2"}, _counting(calls))
    assert 'name="tool"' in first and 'size="2 1 1"' in first
    _write(tmp_path, part_link="gripper")  # only the included file changes
    second = cached_expansion(path, {"size": "2"}, _counting(calls))
    assert 'name="gripper"' in second and len(calls) == 2
    path.write_text(MAIN.format(folder=tmp_path).replace('default="1"', 'default="3"'))
    assert 'size="3 1 1"' in cached_expansion(path, {}, _counting(calls)) and len(calls) == 3


def test_a_corrupt_entry_is_rebuilt(cache, tmp_path) -> None:
    path = _write(tmp_path)
    expected = expand_xacro(path, {})
    (entry,) = cache.glob("*.json")
    entry.write_text('{"format": 1, "urdf": ')  # cut short
    calls: list[str] = []
    assert cached_expansion(path, {}, _counting(calls)) == expected and len(calls) == 1
    assert cached_expansion(path, {}, _counting(calls)) == expected and len(calls) == 1  # rewritten whole


def test_an_unwritable_cache_folder_only_costs_the_expansion(tmp_path, monkeypatch) -> None:
    blocker = tmp_path / "a file"
    blocker.write_text("")
    monkeypatch.setenv("REDRES_CACHE_DIR", str(blocker / "cache"))  # under a file: cannot be created
    path = _write(tmp_path)
    calls: list[str] = []
    assert 'name="tool"' in cached_expansion(path, {}, _counting(calls))
    assert 'name="tool"' in cached_expansion(path, {}, _counting(calls)) and len(calls) == 2
