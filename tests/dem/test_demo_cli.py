"""``soilbin demo``: --out checked before the table; a rerun replaces the earlier demo's files.

The solver is stubbed (a step counter, no contacts): these tests are about the output
folder, and the real kernels would compile for half a minute on a fresh Numba cache.
"""

import xml.etree.ElementTree as ET

import pytest

import soilbin.dem.solver as dem_solver
import soilbin.dem.state as dem_state
import soilbin.verification as verification
from soilbin.cli import main


class _Steps:
    seconds = 1e-4


class _CountingSolver:
    """Advances ``state.step``/``state.time`` and calls the callback like SolverDEM.run."""

    def __init__(self, model, *, dt, skin, threads):
        self.dt, self.threads, self.critical_dt = dt, threads or 1, _Steps()

    def run(self, state, *, steps, callback, callback_every, progress, description):
        for _ in range(steps):
            state.step += 1
            state.time += self.dt
            if state.step % callback_every == 0:
                callback(state)


@pytest.fixture
def stub_solver(monkeypatch):
    monkeypatch.setattr(dem_solver, "SolverDEM", _CountingSolver)
    # no neighbour list is built without the real solver
    monkeypatch.setattr(dem_state.DemState, "coordination_number", lambda self, model: 0.0)


def _pvd_files(path):
    return [ds.get("file") for ds in ET.parse(path).getroot().iter("DataSet")]


def test_a_second_demo_into_one_folder_replaces_the_first(tmp_path, stub_solver, capsys):
    out = tmp_path / "demo"
    keep = out / "notes.txt"
    out.mkdir()
    keep.write_text("mine", encoding="utf-8")
    common = ["demo", "--skip-verify", "--particles", "14", "--out", str(out), "--json"]
    assert main([*common, "--steps", "4", "--frames", "4"]) == 0
    assert len(_pvd_files(out / "particles.pvd")) == 5
    assert main([*common, "--steps", "2", "--frames", "1"]) == 0
    capsys.readouterr()
    frames = _pvd_files(out / "particles.pvd")
    assert frames == ["particles_00000000.vtu", "particles_00000002.vtu"]  # this run's only
    assert sorted(p.name for p in out.glob("particles_*.vtu")) == frames  # no stale frames
    assert (out / "walls.vtu").is_file()
    assert keep.read_text(encoding="utf-8") == "mine"  # the user's other files stay


def test_a_file_as_out_is_refused_before_the_verification_table(tmp_path, monkeypatch, capsys):
    def never(*args, **kwargs):
        raise AssertionError("the verification table ran before --out was checked")

    monkeypatch.setattr(verification, "run_checks", never)
    afile = tmp_path / "afile"
    afile.write_text("", encoding="utf-8")
    assert main(["demo", "--out", str(afile)]) == 2
    err = capsys.readouterr().err
    assert f"--out {afile}: is a file, not a folder" in err and "Traceback" not in err


def test_a_too_small_count_names_the_flag_and_its_value(capsys):
    assert main(["demo", "--particles", "3", "--skip-verify"]) == 2
    assert "--particles 3: must be at least 14" in capsys.readouterr().err


@pytest.mark.parametrize(("steps", "frames", "written"), [
    (10, 3, [0, 3, 6, 9, 10]),   # the last step too, though 3 does not divide 10
    (8, 4, [0, 2, 4, 6, 8]),     # it is not written twice
    (3, 5, [0, 1, 2, 3]),        # more frames than steps: every step
])
def test_demo_writes_the_initial_frame_every_nth_step_and_the_last(
        tmp_path, stub_solver, capsys, steps, frames, written):
    out = tmp_path / "demo"
    assert main(["demo", "--skip-verify", "--particles", "14", "--out", str(out), "--json",
                 "--steps", str(steps), "--frames", str(frames)]) == 0
    capsys.readouterr()
    assert _pvd_files(out / "particles.pvd") == [f"particles_{k:08d}.vtu" for k in written]
    assert sorted(p.name for p in out.glob("particles_*.vtu")) == _pvd_files(
        out / "particles.pvd")


@pytest.mark.parametrize("threads", ["0", "-2", "100000"])
def test_bad_threads_is_refused_before_the_earlier_demo_is_removed(tmp_path, stub_solver,
                                                                   capsys, threads):
    out = tmp_path / "demo"
    common = ["demo", "--skip-verify", "--particles", "14", "--out", str(out), "--json",
              "--steps", "2", "--frames", "1"]
    assert main(common) == 0
    before = sorted(p.name for p in out.iterdir())
    capsys.readouterr()
    assert main([*common, "--threads", threads]) == 2
    err = capsys.readouterr().err
    assert f"--threads {threads}: must lie in 1.." in err and "Traceback" not in err
    assert sorted(p.name for p in out.iterdir()) == before  # the earlier demo kept
