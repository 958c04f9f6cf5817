"""The tutorials run headless and print what they promise."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

TUTORIALS = Path(__file__).resolve().parents[1] / "tutorials"


def test_load_closed_chain_tutorial():
    result = subprocess.run([sys.executable, str(TUTORIALS / "01_load_closed_chain.py")],
                            capture_output=True, text=True, check=True)
    assert "redundancy=3" in result.stdout
    residual = float(result.stdout.split("loop residual [m]:")[1].split()[0])
    assert residual < 1e-10


def test_plan_tutorial_on_the_three_rrr():
    result = subprocess.run([sys.executable, str(TUTORIALS / "02_plan_pick_and_place.py"), "--variant", "3RRR"],
                            capture_output=True, text=True, check=True)
    assert "det A changes sign 2 times" in result.stdout


@pytest.mark.slow
def test_run_on_drives_tutorial():
    result = subprocess.run([sys.executable, str(TUTORIALS / "03_run_on_drives.py")],
                            capture_output=True, text=True, check=True)
    assert "zeta_1: 1433.6 qc/mm, 0.1 m/s = 2100 rpm" in result.stdout  # 4 * 1024 * 3.5 / 10 mm; 3.5 * 60 / 10 mm
    for backend in ("sim", "epos2"):
        line = next(row for row in result.stdout.splitlines() if row.startswith(f"{backend}: "))
        assert "completed" in line and float(line.split("final error ")[1].split()[0]) <= 1.0
    assert "stopped: zeta_2 (node 5)" in result.stdout and "every axis halted" in result.stdout
    assert "fault log: fault" in result.stdout


def test_redundant_arm_tutorial_keeps_the_panda_inside_where_the_held_joint_leaves():
    result = subprocess.run([sys.executable, str(TUTORIALS / "04_plan_a_redundant_arm.py")],
                            capture_output=True, text=True, check=True)

    def figure(line_start: str, name: str) -> float:
        line = next(row for row in result.stdout.splitlines() if row.startswith(line_start))
        return float(line.split(name)[1].split()[0])

    refusal = next(row for row in result.stdout.splitlines() if "refused at t = " in row)
    assert "panda_joint7" in refusal
    assert 2.0 < float(refusal.split("t = ")[1].split()[0]) < 3.0  # reach.toml: near t = 2.5 s of 3 s
    assert float(refusal.split("would reach ")[1].split()[0]) > float(refusal.split("past its limit ")[1].split()[0])
    margin_with = figure("with self-motion: joint-limit", "joint-limit margin")
    margin_without = figure("without self-motion, up to", "joint-limit margin")
    assert margin_with > 0.05 and 0.0 <= margin_without < 0.01 < margin_with
    assert figure("with self-motion: joint-limit", "smallest manipulability") > 0.0
    assert figure("without self-motion, up to", "smallest manipulability") > 0.0
