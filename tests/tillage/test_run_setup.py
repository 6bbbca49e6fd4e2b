"""``soilbin till`` before the first step: the roller built once, and the scene's
warnings kept in the outputs (review 2026-12-25).

Cheap: no tillage is simulated past one time step, on the session's tiny bin
(``conftest.py``).
"""

import json
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
FIELD_SCENE = ROOT / "examples" / "tillage" / "field_1100mh_120rpm.toml"


class _Built(Exception):
    """Raised by the stand-in for run_tillage, carrying the setup it was given."""


def _stop_before_the_run(monkeypatch):
    import soilbin.tillage.simulation as simulation

    def stop(setup, **kwargs):
        raise _Built(setup)

    monkeypatch.setattr(simulation, "run_tillage", stop)


# -- the roller is built once ------------------------------------------------------------

def test_till_builds_the_roller_once_and_the_setup_is_unchanged(tiny_scene, tiny_bin,
                                                                bin_cache, tmp_path,
                                                                monkeypatch):
    import soilbin.tillage.roller as roller_module
    from soilbin.cli import main
    from soilbin.tillage.scene import build_tillage

    reference = build_tillage(tiny_scene, tiny_bin)  # builds its own roller
    builds = []
    build_roller = roller_module.build_roller

    def counted(config=None):
        builds.append(config)
        return build_roller(config)

    monkeypatch.setattr(roller_module, "build_roller", counted)
    _stop_before_the_run(monkeypatch)
    with pytest.raises(_Built) as info:
        main(["till", str(FIELD_SCENE), "--scale", "tiny", "--cache", str(bin_cache),
              "--out", str(tmp_path / "out"), "--no-progress", "--no-plots"])
    setup = info.value.args[0]
    assert setup.soil_bin.reused and setup.soil_bin.key == tiny_bin.key
    # the check before the settling built it; build_tillage reused that one
    assert len(builds) == 1, builds
    assert builds[0] == tiny_scene.roller
    # and the run is the one build_tillage makes with a roller of its own
    assert setup.dt == reference.dt and setup.mesh_labels == reference.mesh_labels
    assert [(s.name, s.steps) for s in setup.stages] == [(s.name, s.steps)
                                                          for s in reference.stages]
    np.testing.assert_array_equal(setup.axis_start, reference.axis_start)
    assert (setup.sink_speed, setup.blade_y_range, setup.half_chord, setup.tracked) == (
        reference.sink_speed, reference.blade_y_range, reference.half_chord,
        reference.tracked)
    for ours, theirs in zip(setup.stages, reference.stages, strict=True):
        np.testing.assert_array_equal(ours.axis_point, theirs.axis_point)
        assert len(ours.model.meshes) == len(theirs.model.meshes) == len(setup.mesh_labels)
        for a, b in zip(ours.model.meshes, theirs.model.meshes, strict=True):
            np.testing.assert_array_equal(a.mesh.vertices, b.mesh.vertices)
            np.testing.assert_array_equal(a.mesh.triangles, b.mesh.triangles)
            np.testing.assert_array_equal(a.torque_point, b.torque_point)
    for name, mask in reference.layer_masks.items():
        np.testing.assert_array_equal(setup.layer_masks[name], mask)


def test_build_tillage_refuses_a_roller_of_another_configuration(tiny_scene, tiny_bin):
    from soilbin.tillage.roller import build_roller
    from soilbin.tillage.scene import build_tillage

    other = build_roller(tiny_scene.roller.model_copy(update={"layout": "section"}))
    with pytest.raises(ValueError, match="another configuration than scene.roller"):
        build_tillage(tiny_scene, tiny_bin, roller=other)


# -- a blade partly outside the bin: the warning is kept in the outputs -------------------

def test_a_roller_partly_outside_the_bin_is_recorded_in_the_summary(tiny_bin, bin_cache,
                                                                    tmp_path, monkeypatch,
                                                                    capsys):
    import soilbin.tillage.simulation as simulation
    from soilbin.cli import main

    text = FIELD_SCENE.read_text(encoding="utf-8")
    scene = tmp_path / "offset.toml"
    # the tiny bin is 150 mm wide: the blade's span centred on its side wall
    scene.write_text(text.replace("[placement]\n", "[placement]\nlateral_offset_mm = 75.0\n"
                                  , 1).replace("vtk = true", "vtk = false", 1),
                     encoding="utf-8")
    run_tillage = simulation.run_tillage

    def one_step(setup, **kwargs):
        setup.stages = setup.stages[:1]
        setup.stages[0].steps = 1
        return run_tillage(setup, **kwargs)

    monkeypatch.setattr(simulation, "run_tillage", one_step)
    out = tmp_path / "out"
    assert main(["till", str(scene), "--scale", "tiny", "--cache", str(bin_cache), "--out",
                 str(out), "--no-progress", "--no-plots"]) == 0
    captured = capsys.readouterr()
    (warning,) = [line.split("soilbin till: warning: ", 1)[1]
                  for line in captured.err.splitlines() if "partly outside" in line]
    assert "partly outside the bin (y = 0 .. 150.0 mm)" in warning
    summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    assert summary["soil_bin"]["key"] == tiny_bin.key
    assert summary["warnings"] == [warning]
    assert f"warning: {warning}" in captured.out.splitlines()  # beside the figures too


def test_a_roller_inside_the_bin_has_no_warnings_in_the_summary(tiny_scene, tiny_bin):
    from soilbin.tillage.scene import build_tillage
    from soilbin.tillage.simulation import run_tillage

    setup = build_tillage(tiny_scene, tiny_bin)
    assert setup.warnings == []
    setup.stages = setup.stages[:1]
    setup.stages[0].steps = 1
    summary, _ = run_tillage(setup, out_dir=None, plots=False)
    assert summary.as_dict()["warnings"] == []
