"""docs/formats.md against the code: every documented key is accepted (or written), every
accepted (or written) key is documented."""

from __future__ import annotations

import json
import re
import tomllib
from pathlib import Path

import numpy as np
import pytest

import redres
from redres.costs import COSTS
from redres.exceptions import ConfigError
from redres.formats import CONFIG_SECTIONS
from redres.planning import load_config
from redres.tasks import load_task

REFERENCE = Path(__file__).resolve().parents[1] / "docs" / "formats.md"
SHORT_TASK = Path(__file__).parent / "data" / "short_task.toml"


def _table(heading: str, which: int = 0) -> list[list[str]]:
    """Rows (cells, stripped) of table number ``which`` under ``heading`` of the reference."""
    text = REFERENCE.read_text()
    section = text.split(f"\n{heading}\n", 1)[1].split("\n## ", 1)[0]
    tables, current = [], []
    for line in section.splitlines():
        if line.startswith("|"):
            current.append([cell.strip() for cell in line.strip("|").split("|")])
        elif current:
            tables.append(current)
            current = []
    if current:
        tables.append(current)
    rows = tables[which][2:]  # past the header and the rule
    assert rows, heading
    return rows


def _keys(rows: list[list[str]]) -> list[str]:
    return [re.fullmatch(r"`([^`]+)`", row[0]).group(1) for row in rows if row[0].startswith("`")]


def _write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


# ---------------------------------------------------------------- tasks
def test_every_documented_task_key_is_read(tmp_path):
    rows = _table("## Task files (TOML)")
    examples = {key: row[3].strip("`") for key, row in zip(_keys(rows), rows)}
    assert set(examples) == {"name", "coordinates", "dt", "profile", "poses", "durations"}
    text = "\n".join(f"{key} = {value}" for key, value in examples.items())
    task = load_task(_write(tmp_path / "task.toml", text))
    assert task.name == tomllib.loads(text)["name"] and task.dt == examples_number(examples["dt"])
    assert task.coordinates == tuple(tomllib.loads(text)["coordinates"])
    np.testing.assert_allclose(task.poses[[0, -1]], tomllib.loads(text)["poses"])
    assert task.time[-1] == pytest.approx(sum(tomllib.loads(text)["durations"]))
    for key in ("coordinates", "dt", "poses", "durations"):  # the required ones: missing, named
        without = "\n".join(f"{k} = {v}" for k, v in examples.items() if k != key)
        with pytest.raises(ConfigError, match=key):
            load_task(_write(tmp_path / f"without_{key}.toml", without))
    with pytest.raises(ConfigError, match="profile"):
        load_task(_write(tmp_path / "profile.toml", text.replace('"quintic"', '"linear"')))


def examples_number(text: str) -> float:
    return float(tomllib.loads(f"x = {text}")["x"])


def test_the_documented_csv_columns_are_read(tmp_path):
    rows = _table("## Task files (CSV)")
    assert rows[0][0] == "`t`" and rows[0][1] == "s"
    task = load_task(_write(tmp_path / "task.csv", "t,x,y,rz\n0.5,0,0,0\n0.51,0.01,0,0.1\n0.52,0.02,0,0.2\n"))
    assert task.coordinates == ("x", "y", "rz") and task.dt == pytest.approx(0.01)
    np.testing.assert_allclose(task.time, [0.0, 0.01, 0.02])  # from the first sample


# ---------------------------------------------------------------- planning configs
def _config_rows() -> dict[str, str]:
    rows = _table("## Planning configs (TOML)")
    return {key: row[3].strip("`") for key, row in zip(_keys(rows), rows)}


def test_every_documented_config_key_is_accepted(tmp_path):
    documented = _config_rows()
    sections: dict[str, list[str]] = {}
    top = []
    for key, example in documented.items():
        if "." in key:
            section, name = key.split(".", 1)
            if name != "<name>":
                sections.setdefault(section, []).append(f"{name} = {example}")
        else:
            top.append(f"{key} = {example}")
    text = "\n".join(top) + "\n" + "\n".join(f"[{s}]\n" + "\n".join(lines) for s, lines in sections.items())
    config = load_config(_write(tmp_path / "plan.toml", text))
    data = tomllib.loads(text)
    assert config.costs == data["costs"]
    assert config.method == data["smoothing"]["method"]
    assert {k: v for k, v in config.smoothing.items()} == {k: v for k, v in data["smoothing"].items()
                                                           if k != "method"}
    assert config.limits == data["limits"]
    assert (config.tolerance, config.accuracy) == (data["gradient_projection"]["tolerance"],
                                                   data["gradient_projection"]["accuracy"])


def test_every_accepted_config_key_is_documented(tmp_path):
    """The config schema (redres.formats.CONFIG_SECTIONS, which the loader checks against) is documented."""
    documented = _config_rows()
    sections = {key.split(".")[0] for key in documented}
    with pytest.raises(ConfigError, match="unknown section 'not_a_section'"):
        load_config(_write(tmp_path / "section.toml", "[not_a_section]\nx = 1\n"))
    assert set(CONFIG_SECTIONS) <= sections
    for section in ("smoothing", "limits", "gradient_projection"):
        with pytest.raises(ConfigError, match="unknown key 'not_a_key'"):
            load_config(_write(tmp_path / f"{section}.toml", f"[{section}]\nnot_a_key = 1\n"))
        keys = {key.split(".", 1)[1] for key in documented if key.startswith(f"{section}.")}
        assert set(CONFIG_SECTIONS[section]) <= keys, section
    documented_costs = {key.split(".", 1)[1] for key in documented if key.startswith("costs.")}
    # redres's own costs (a test may have registered one of its own before)
    assert documented_costs == {name for name in COSTS.available() if COSTS.get(name).__module__.startswith("redres.")}


# ---------------------------------------------------------------- plan files
@pytest.fixture(scope="module")
def plan_file(tmp_path_factory) -> Path:
    plan = redres.plan(redres.load("3prrr"), SHORT_TASK)
    return plan.save(tmp_path_factory.mktemp("plan") / "plan.npz")


def test_plan_file_arrays_are_the_documented_ones(plan_file):
    rows = _table("## Plan files", 0)
    with np.load(plan_file, allow_pickle=False) as archive:
        assert set(archive.files) == set(_keys(rows))
        meta = json.loads(str(archive["meta"]))
    units = meta["units"]
    for key, row in zip(_keys(rows), rows):
        if key in units and key != "det_a":  # det A's scale is arbitrary: its unit is a sentence
            column_units = {units[key]} if isinstance(units[key], str) else set(units[key])
            documented = {unit.strip() for unit in row[2].split(",")}
            assert column_units <= documented, (key, column_units, documented)


@pytest.fixture(scope="module")
def null_space_plan_file(tmp_path_factory) -> Path:
    """A plan of the null-space form (a serial arm, a short path): its meta has keys of its own."""
    from dataclasses import replace

    from redres.planning import default_config

    robot = redres.load("panda")
    task = tmp_path_factory.mktemp("arm") / "short.toml"
    task.write_text('name = "short"\ncoordinates = ["x", "y", "z", "rx", "ry", "rz"]\ndt = 0.01\n'
                    'profile = "se3_line"\nposes = [[0, 0, 0, 0, 0, 0], [0.02, 0, 0.01, 0, 0, 0.1]]\ndurations = [1.0]\n')
    plan = redres.plan(robot, task, replace(default_config(robot), parametrisation="null_space"))
    return plan.save(task.with_suffix(".npz"))


def test_plan_meta_keys_are_the_documented_ones(plan_file, null_space_plan_file):
    rows = _table("## Plan files", 1)
    documented = {key: row[2] for key, row in zip(_keys(rows), rows)}
    found: set[str] = set()
    for path in (plan_file, null_space_plan_file):
        with np.load(path, allow_pickle=False) as archive:
            meta = json.loads(str(archive["meta"]))
        assert set(meta) <= set(documented), path
        found |= set(meta)
        for section in ("gradient_projection", "smoothing", "weights", "limits"):  # their fields, named
            for field in meta[section]:
                assert f"`{field}`" in documented[section], (section, field)
    assert found == set(documented)
