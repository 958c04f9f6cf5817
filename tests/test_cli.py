"""The command line: version, argument checks before any work, help texts."""

from __future__ import annotations

import importlib.metadata
import importlib.util
import re
from pathlib import Path

import pytest

import redres
import redres.model
import redres.planning
from redres.cli import build_parser, main


def test_version_is_the_installed_distribution_s(capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["--version"])
    assert exit_info.value.code == 0
    assert capsys.readouterr().out.strip() == f"redres {importlib.metadata.version('redres')}"


def _variant_names_accepted_by_the_xacro(path: Path) -> list[str]:
    """The ``variant_names`` property that the xacro itself checks its argument against."""
    match = re.search(r'name="variant_names"\s+value="\$\{\[(.*?)\]\}"', path.read_text(), re.S)
    assert match, f"{path} has no variant_names property"
    return re.findall(r"'([^']+)'", match.group(1))


@pytest.fixture
def no_work(monkeypatch):
    """Loading a robot or planning fails the test: the checks must come first."""
    def refuse(*args, **kwargs):
        raise AssertionError("work started before the arguments were checked")

    monkeypatch.setattr(redres.model, "load", refuse)
    monkeypatch.setattr(redres.planning, "plan", refuse)


def _one_line_error(capsys, argv: list[str]) -> str:
    assert main(argv) == 2
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, captured.err
    assert lines[0].startswith("redres: error: ")
    assert "Traceback" not in captured.err
    return lines[0]


def test_out_naming_an_existing_folder(tmp_path, capsys, no_work):
    line = _one_line_error(capsys, ["plan", "3prrr", "--out", str(tmp_path)])
    assert f"--out {tmp_path}: is a folder" in line


def test_out_in_a_missing_folder(tmp_path, capsys, no_work):
    line = _one_line_error(capsys, ["plan", "3prrr", "--out", str(tmp_path / "missing" / "plan.npz")])
    assert f"folder {tmp_path / 'missing'} does not exist" in line


def test_out_where_nothing_can_be_written(capsys, no_work):
    line = _one_line_error(capsys, ["plan", "3prrr", "--out", "/proc/plan.npz"])  # even root cannot
    assert "--out: cannot write in folder /proc" in line


def test_plots_naming_a_file(tmp_path, capsys, no_work):
    file = tmp_path / "plots.png"
    file.write_text("")
    line = _one_line_error(capsys, ["plan", "3prrr", "--out", str(tmp_path / "p.npz"), "--plots", str(file)])
    assert f"--plots {file}: is a file; name a folder" in line
    line = _one_line_error(capsys, ["plan", "3prrr", "--out", str(tmp_path / "p.npz"), "--plots",
                                    str(file / "more")])
    assert f"is under {file}, a file" in line
    assert not (tmp_path / "p.npz").exists()


def test_plots_without_matplotlib(tmp_path, capsys, no_work, monkeypatch):
    find_spec = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "matplotlib"
                        else find_spec(name, *a))
    line = _one_line_error(capsys, ["plan", "3prrr", "--out", str(tmp_path / "p.npz"), "--plots",
                                    str(tmp_path / "plots")])
    assert "--plots needs matplotlib: pip install 'redres[plots]'" in line


@pytest.mark.parametrize("option", ["--task", "--config"])
def test_missing_task_or_config_file(tmp_path, capsys, no_work, option):
    line = _one_line_error(capsys, ["plan", "3prrr", option, str(tmp_path / "nope.toml"),
                                    "--out", str(tmp_path / "p.npz")])
    assert f"{option} {tmp_path / 'nope.toml'}: no such file" in line


def test_unknown_robot(tmp_path, capsys, no_work):
    line = _one_line_error(capsys, ["plan", "no_such_robot", "--out", str(tmp_path / "p.npz")])
    assert "'no_such_robot' is neither a bundled robot (" in line and "3prrr" in line


def test_wrong_variant_names_the_valid_ones(tmp_path, capsys, no_work):
    line = _one_line_error(capsys, ["plan", "3prrr", "--variant", "4PRRR", "--out", str(tmp_path / "p.npz")])
    valid = _variant_names_accepted_by_the_xacro(redres.bundled_robots()["3prrr"])
    assert f"unknown variant '4PRRR'; valid: {', '.join(valid)}" in line
    line = _one_line_error(capsys, ["inspect", "five_bar", "--variant", "x"])
    assert "a variant was asked ('x') but this description has none" in line


def test_compare_out_naming_a_file(tmp_path, capsys, no_work):
    file = tmp_path / "table.txt"
    file.write_text("")
    line = _one_line_error(capsys, ["compare", "3prrr", "--out", str(file)])
    assert f"--out {file}: is a file; name a folder" in line


def test_variants_any_case_and_the_one_used_recorded():
    robot = redres.load("3prrr", variant="prrr+2rrr")
    assert robot.variant == "PRRR+2RRR"
    assert robot.redundant_names == ["zeta_1"]
    default = redres.load("3prrr")
    assert default.variant == "3PRRR" and len(default.redundant_names) == 3


def test_plan_help_lists_every_declared_variant(capsys):
    with pytest.raises(SystemExit):
        main(["plan", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    for name, path in redres.bundled_robots().items():
        if path.suffix == ".xacro":
            valid = _variant_names_accepted_by_the_xacro(path)
            assert f"{name}: {', '.join(valid)}" in text


def _help(argv: list[str], capsys) -> str:
    with pytest.raises(SystemExit) as exit_info:
        main(argv + ["--help"])
    assert exit_info.value.code == 0
    return capsys.readouterr().out


def test_top_level_help_is_plain_text(capsys):
    text = _help([], capsys)
    assert "redundancy resolution" in text
    for markup in ("``", ":func:", ":class:", ":meth:"):
        assert markup not in text
    assert {"inspect", "plan", "compare"} <= set(COMMANDS)
    for name in COMMANDS:
        assert re.search(rf"^\s+{name}\s+\S", text, re.M), name


def _commands() -> list[str]:
    """The subcommands, as the top-level help lists them."""
    text = build_parser().format_help()
    listed = text.split("COMMAND\n", 2)[-1].split("\n\n")[0]
    return [line.split()[0] for line in listed.splitlines() if re.match(r"^ {4}\S", line)]


COMMANDS = _commands()


@pytest.mark.parametrize("name", COMMANDS)
def test_every_argument_has_help_and_the_command_an_example(name, capsys):
    text = _help([name], capsys)
    entries: list[list[str]] = []
    section = False
    for line in text.splitlines():
        if line.endswith(":") and not line.startswith(" "):
            section = line in ("positional arguments:", "options:")
            continue
        if section and line.startswith("  ") and not line.startswith("   "):
            entries.append([line])
        elif section and line.startswith("   ") and entries:
            entries[-1].append(line)
    assert entries
    for entry in entries:
        described = re.match(r"^  \S.*?\s{2,}\S", entry[0]) or len(entry) > 1
        assert described, f"{name}: no help for {entry[0].strip()!r}"
    examples = [line.strip() for line in text.split("example")[1].splitlines()[1:] if line.strip()]
    assert examples and all(example.startswith(f"redres {name} ") for example in examples)
    for example in examples:  # each example is a valid invocation
        assert build_parser().parse_args(example.split()[1:]).command == name


@pytest.mark.parametrize("variant, moving", [("PRRR+2RRR", ["zeta_1"]), ("3RRR", [])])
def test_plan_says_when_it_ends_with_an_actuator_moving(tmp_path, capsys, variant, moving):
    """The final velocity is a cost (c_fv), not a constraint: the bundled PRRR+2RRR ends with its carriage
    near its speed limit. The last speed here is the one-sided second-order difference, written out."""
    import numpy as np

    out = tmp_path / "plan.npz"
    assert main(["plan", "3prrr", "--variant", variant, "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    plan = redres.Plan.load(out)
    robot = redres.load("3prrr", variant=variant)
    p, dt = plan.actuated, plan.t[1] - plan.t[0]
    last = np.abs(3 * p[-1] - 4 * p[-2] + p[-3]) / (2 * dt)
    limits = robot.velocity_limit[robot.actuated_v]
    found = [name for name, speed, limit in zip(plan.actuated_names, last, limits) if speed > 0.01 * limit]
    assert found == moving
    if moving:
        speed = last[plan.actuated_names.index(moving[0])]
        assert f"still moving ({moving[0]} at {speed:.3g} m/s)" in printed
    else:
        assert "still moving" not in printed
