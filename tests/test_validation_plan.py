"""Plan files: checked when saved and when loaded (finite, shapes that agree, sizes declared in
the headers), and written safely when the machine fails (full disk, size limit, a killed write)."""

from __future__ import annotations

import errno
import io
import json
import os
import signal
import subprocess
import sys
import textwrap
import zipfile

import numpy as np
import pytest

from redres.exceptions import PlanFileError
from redres.planning import plan_file
from redres.planning.plan_file import Plan


def make_plan(n: int = 20, redundant: int = 2, actuators: int = 3, nq: int = 5) -> Plan:
    """A plan of consistent shapes (values made up; the checks are about form)."""
    rng = np.random.default_rng(1)
    rows = n + 1
    return Plan(t=np.arange(rows) * 0.01, pose=rng.standard_normal((rows, 3)),
                zeta_ref=rng.standard_normal((rows, redundant)), zeta=rng.standard_normal((rows, redundant)),
                zeta_vel=rng.standard_normal((rows, redundant)), zeta_acc=rng.standard_normal((rows, redundant)),
                jerk=rng.standard_normal((n, redundant)), actuated=rng.standard_normal((rows, actuators)),
                actuated_names=[f"m{i}" for i in range(actuators)], q=rng.standard_normal((rows, nq)),
                type2=rng.random(rows), det_a=rng.standard_normal(rows), q_names=[f"j{i}" for i in range(nq)],
                meta={"robot": "test"})


def _arrays(plan: Plan) -> dict:
    arrays = {name: getattr(plan, name) for name in plan_file._SAMPLED + ("jerk",)}
    arrays["actuated_names"] = np.array(plan.actuated_names)
    arrays["q_names"] = np.array(plan.q_names)
    arrays["meta"] = np.array(json.dumps({**plan.meta, "format": plan_file.FORMAT,
                                          "format_version": plan_file.FORMAT_VERSION}))
    return arrays


def test_round_trip(tmp_path):
    plan = make_plan()
    loaded = Plan.load(plan.save(tmp_path / "plan.npz"))
    for name in plan_file._SAMPLED + ("jerk",):
        np.testing.assert_array_equal(getattr(loaded, name), getattr(plan, name))
    assert loaded.actuated_names == plan.actuated_names and loaded.q_names == plan.q_names
    assert loaded.meta["robot"] == "test"


@pytest.mark.parametrize("change, message", [
    (lambda p: p.zeta.__setitem__((4, 1), np.nan), r"zeta: not finite at row 4 \(t = 0.04 s\)"),
    (lambda p: p.q.__setitem__((7, 0), np.inf), r"q: not finite at row 7"),
    (lambda p: setattr(p, "actuated", p.actuated[:-1]), r"actuated: 20 rows, but t has 21 samples"),
    (lambda p: setattr(p, "jerk", p.jerk[:, :1]), r"jerk: 1 columns, but zeta has 2"),
    (lambda p: setattr(p, "jerk", p.jerk[1:]), r"jerk: 19 rows, expected one per step \(20\)"),
    (lambda p: setattr(p, "actuated_names", ["m0"]), r"actuated: 3 columns, but 1 actuated_names"),
    (lambda p: setattr(p, "q_names", ["j0"]), r"q: 5 columns, but 1 q_names"),
    (lambda p: setattr(p, "t", p.t[::-1].copy()), r"t: times must increase"),
    (lambda p: setattr(p, "type2", p.type2[:, None]), r"type2: expected 1 dimensions"),
], ids=["nan", "inf", "length", "columns", "jerk rows", "names", "q names", "time", "dimensions"])
def test_inconsistent_or_non_finite_plans_are_neither_saved_nor_loaded(tmp_path, change, message):
    plan = make_plan()
    change(plan)
    with pytest.raises(PlanFileError, match=message):
        plan.save(tmp_path / "plan.npz")
    assert not list(tmp_path.iterdir())  # nothing written, no temporary left
    written = tmp_path / "written.npz"  # the same arrays written by another program
    np.savez(written, **_arrays(plan))
    with pytest.raises(PlanFileError, match=message) as error:
        Plan.load(written)
    assert str(written) in str(error.value)


def test_meta_that_is_a_json_list(tmp_path):
    arrays = _arrays(make_plan())
    arrays["meta"] = np.array(json.dumps([1, 2]))
    np.savez(tmp_path / "plan.npz", **arrays)
    with pytest.raises(PlanFileError, match="meta: expected a JSON object, found a list"):
        Plan.load(tmp_path / "plan.npz")


def _npy_header(shape: tuple[int, ...]) -> bytes:
    stream = io.BytesIO()
    np.lib.format.write_array_header_1_0(stream, {"descr": "<f8", "fortran_order": False, "shape": shape})
    return stream.getvalue()


def test_a_member_declaring_8_tb_is_refused_before_allocating(tmp_path, monkeypatch):
    path = tmp_path / "plan.npz"
    with zipfile.ZipFile(path, "w") as archive:  # first member: an npy header of 1e12 doubles, 16 bytes of data
        archive.writestr("t.npy", _npy_header((10**12,)) + b"\0" * 16)
        for name, value in _arrays(make_plan()).items():
            if name != "t":
                stream = io.BytesIO()
                np.save(stream, value)
                archive.writestr(f"{name}.npy", stream.getvalue())
    monkeypatch.setattr(np.lib.format, "read_array", lambda *a, **k: pytest.fail("read before the check"))
    with pytest.raises(PlanFileError, match=r"member 't.npy' declares an array of 8,000,000,000,000 bytes"):
        Plan.load(path)


def test_a_zip_header_declaring_more_than_the_file(tmp_path):
    path = tmp_path / "plan.npz"
    make_plan().save(path)
    data = bytearray(path.read_bytes())
    central = data.rfind(b"PK\x01\x02")  # the last member's central directory entry
    data[central + 24:central + 28] = (0xFFFFFFF0).to_bytes(4, "little")  # its uncompressed size
    path.write_bytes(bytes(data))
    with pytest.raises(PlanFileError, match=r"declares 4,294,967,280 bytes in a file of"):
        Plan.load(path)


@pytest.mark.parametrize("content, message", [
    (b"", "not a zip archive"), (b"PK\x03\x04" + bytes(100), "not a"), (bytes(range(256)) * 8, "not a zip archive"),
], ids=["empty", "truncated zip", "binary"])
def test_files_that_are_not_plans(tmp_path, content, message):
    path = tmp_path / "plan.npz"
    path.write_bytes(content)
    with pytest.raises(PlanFileError, match=message):
        Plan.load(path)


def test_a_folder_is_not_a_plan(tmp_path):
    with pytest.raises(PlanFileError, match="not a file"):
        Plan.load(tmp_path)


# ------------------------------------------------------------- faults of the machine

def test_file_size_limit_while_saving_keeps_the_old_plan(tmp_path):
    """Under RLIMIT_FSIZE (as a quota would): PlanFileError in one line, the old file intact, no temporary."""
    old = make_plan(n=5)
    path = old.save(tmp_path / "plan.npz")
    before = path.read_bytes()
    script = textwrap.dedent(f"""
        import resource, sys
        sys.path.insert(0, {os.path.dirname(__file__)!r})
        from test_validation_plan import make_plan
        from redres.exceptions import PlanFileError
        plan = make_plan(n=20000)  # ~5 MB
        resource.setrlimit(resource.RLIMIT_FSIZE, (1 << 20, 1 << 20))
        try:
            plan.save({str(path)!r})
        except PlanFileError as error:
            print(error)
            sys.exit(3)
    """)
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert result.returncode == 3, result.stderr
    assert result.stdout.count("\n") == 1 and "File too large" in result.stdout and "unchanged" in result.stdout
    assert path.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["plan.npz"]


def test_full_disk_while_saving_keeps_the_old_plan(tmp_path, monkeypatch):
    """Writes fail with ENOSPC after 64 kB (a full disk)."""
    path = make_plan(n=5).save(tmp_path / "plan.npz")
    before = path.read_bytes()
    real_fdopen = os.fdopen

    class FullDisk(io.RawIOBase):
        def __init__(self, stream):
            self.stream, self.written = stream, 0

        def writable(self):
            return True

        def write(self, data):
            if self.written + len(data) > 65536:
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
            self.written += len(data)
            return self.stream.write(data)

        def fileno(self):
            return self.stream.fileno()

        def close(self):
            self.stream.close()
            super().close()

    monkeypatch.setattr(plan_file.os, "fdopen", lambda fd, mode: FullDisk(real_fdopen(fd, mode)))
    with pytest.raises(PlanFileError, match=r"cannot write the plan: No space left on device .*unchanged"):
        make_plan(n=20000).save(path)
    assert path.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["plan.npz"]


def _writer_holding_a_temporary(path) -> subprocess.Popen:
    """A process that opened and locked a temporary beside ``path``, as a save does, and waits."""
    script = textwrap.dedent(f"""
        import sys, time
        from pathlib import Path
        from redres.planning import plan_file
        descriptor, temporary = plan_file._new_file_beside(Path({str(path)!r}))
        plan_file._hold(descriptor)
        print(temporary, flush=True)
        time.sleep(60)
    """)
    return subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)


def test_temporaries_of_a_killed_write_are_removed_by_the_next_write(tmp_path):
    path = tmp_path / "plan.npz"
    writer = _writer_holding_a_temporary(path)
    temporary = writer.stdout.readline().strip()
    assert os.path.exists(temporary)
    make_plan().save(path)  # a live writer's temporary is left alone
    assert os.path.exists(temporary)
    writer.send_signal(signal.SIGKILL)
    writer.wait(timeout=30)
    writer.stdout.close()
    other = tmp_path / ".other.npz.0123456789ab.tmp"  # another file's temporary is not ours to remove
    other.write_bytes(b"x")
    make_plan().save(path)
    assert not os.path.exists(temporary)
    assert sorted(p.name for p in tmp_path.iterdir()) == [".other.npz.0123456789ab.tmp", "plan.npz"]
    Plan.load(path)
