"""VTK output (round trip through meshio, .pvd series) and atomic checkpoints."""

import json
import xml.etree.ElementTree as ET

import meshio
import numpy as np
import pytest

import soilbin.dem.checkpoint as checkpoint_module
from soilbin.dem.checkpoint import checkpoint_load, checkpoint_save
from soilbin.dem.kinematics import KinematicsRotation, pose_at
from soilbin.dem.meshes import mesh_box, mesh_plate
from soilbin.dem.model import DemModelBuilder
from soilbin.dem.vtk_output import PvdCollection, StateVtkWriter, VtkSeries, vtk_write_particles
from soilbin.errors import InputError
from soilbin.materials import ContactPair, Material


def particles(n=40, seed=0):
    rng = np.random.default_rng(seed)
    return dict(positions=rng.normal(size=(n, 3)), radii=rng.uniform(0.005, 0.006, n),
                velocities=rng.normal(size=(n, 3)), template_ids=rng.integers(0, 3, n))


def test_particles_round_trip_through_meshio(tmp_path):
    p = particles()
    force = np.arange(40 * 3, dtype=float).reshape(40, 3)
    path = vtk_write_particles(tmp_path / "p.vtu", **p, fields={"force_N": force})
    back = meshio.read(path)
    np.testing.assert_array_equal(back.points, p["positions"])   # binary: bit for bit
    np.testing.assert_array_equal(back.point_data["radius"], p["radii"])
    np.testing.assert_array_equal(back.point_data["velocity"], p["velocities"])
    np.testing.assert_array_equal(back.point_data["template_id"], p["template_ids"])
    np.testing.assert_array_equal(back.point_data["force_N"], force)
    assert back.cells[0].type == "vertex" and len(back.cells[0].data) == 40
    with pytest.raises(InputError, match="radii"):
        vtk_write_particles(tmp_path / "bad.vtu", **{**p, "radii": np.ones(3)})


def test_series_lists_steps_and_meshes_carry_their_pose(tmp_path):
    series = VtkSeries(directory=tmp_path, name="particles")
    box = mesh_box(lower=(0, 0, 0), upper=(0.1, 0.2, 0.3))
    tool = VtkSeries(directory=tmp_path, name="tool")
    kin = KinematicsRotation(axis=(0, 0, 1), angular_speed=1.0)
    for step in (0, 100, 200):
        t = step * 1e-3
        series.write_particles(step=step, time=t, **particles(seed=step))
        R, d = pose_at(kin, time=t)
        tool.write_mesh(step=step, time=t, mesh=box, rotation=R, translation=d)
    root = ET.parse(tmp_path / "particles.pvd").getroot()
    files = [(float(ds.get("timestep")), ds.get("file")) for ds in root.iter("DataSet")]
    assert files == [(0.0, "particles_00000000.vtu"), (0.1, "particles_00000100.vtu"),
                     (0.2, "particles_00000200.vtu")]
    for _, f in files:
        assert (tmp_path / f).exists()
    back = meshio.read(tmp_path / "tool_00000200.vtu")
    R, d = pose_at(kin, time=0.2)
    np.testing.assert_allclose(back.points, box.vertices @ R.T + d, atol=1e-15)
    np.testing.assert_array_equal(back.cells[0].data, box.triangles)
    # a restarted run reopens the collection and drops the steps after the checkpoint
    again = PvdCollection(tmp_path / "particles.pvd")
    again.truncate_after(0.1)
    assert [e[0] for e in PvdCollection(tmp_path / "particles.pvd").entries] == [0.0, 0.1]
    assert not list(tmp_path.glob(".*.tmp"))   # atomic writes left no temporaries


def test_mesh_names_that_are_not_file_names_give_readable_series(tmp_path):
    """Names with XML characters, a slash, a leading '..', 'particles' or a shared file name:
    every .pvd parses, lists files in the folder that exist, and reads back."""
    b = DemModelBuilder()
    b.add_material(Material(name="s", density=2600.0, shear_modulus=5e7, poisson_ratio=0.3))
    b.set_contact_pair("s", "s", ContactPair(restitution=0.5, static_friction=0.3))
    b.add_spheres(positions=[[0, 0, 0.01]], radii=0.005, material="s")
    names = ['R&D "blade" <1>', "tine/left", "../up", "particles", "a b", "a_b", ""]
    for name in names:
        b.add_wall_mesh(mesh_plate(size_x=0.1, size_y=0.1, name=name), material="s")
    model, state = b.finalize()
    StateVtkWriter(model, tmp_path / "vtk")(state)
    pvds = sorted(p.name for p in (tmp_path / "vtk").iterdir() if p.suffix == ".pvd")
    assert pvds == sorted(["R_D_blade_1_.pvd", "tine_left.pvd", "_up.pvd",
                           "mesh3_particles.pvd", "mesh4_a_b.pvd", "mesh5_a_b.pvd",
                           "mesh6_.pvd", "particles.pvd"])
    for pvd in pvds:
        (dataset,) = ET.parse(tmp_path / "vtk" / pvd).getroot().iter("DataSet")
        assert dataset.get("file") == pvd[:-4] + "_00000000.vtu"
        assert (tmp_path / "vtk" / dataset.get("file")).is_file()
    StateVtkWriter(model, tmp_path / "vtk")   # a second writer reads them back
    assert not (tmp_path / "up.pvd").exists()


def test_pvd_file_names_are_escaped(tmp_path):
    collection = PvdCollection(tmp_path / "s.pvd")
    collection.add(time=0.0, file='R&D "x" <1>.vtu')
    assert PvdCollection(tmp_path / "s.pvd").entries == [(0.0, 'R&D "x" <1>.vtu')]


def state(seed):
    rng = np.random.default_rng(seed)
    return {"x": rng.normal(size=(100, 3)), "q": rng.normal(size=(100, 4)),
            "history": rng.normal(size=(100, 12, 3)).astype(np.float32),
            "slots": rng.integers(-1, 100, (100, 12))}


def test_checkpoint_round_trip_bit_for_bit(tmp_path):
    s = state(1)
    path = checkpoint_save(tmp_path / "ck.npz", arrays=s, metadata={"step": 10, "time": 0.5})
    arrays, meta = checkpoint_load(path)
    assert meta == {"step": 10, "time": 0.5}
    for key, value in s.items():
        assert arrays[key].dtype == value.dtype
        np.testing.assert_array_equal(arrays[key], value)


def test_crash_while_writing_keeps_previous_checkpoint(tmp_path, monkeypatch):
    path = tmp_path / "latest.npz"
    checkpoint_save(path, arrays=state(1), metadata={"step": 1})

    def crashing_savez(f, **payload):
        f.write(b"PK\x03\x04 half a zip file")   # a partial write ...
        raise RuntimeError("simulated crash")   # ... then the process dies

    monkeypatch.setattr(checkpoint_module.np, "savez", crashing_savez)
    with pytest.raises(RuntimeError, match="simulated crash"):
        checkpoint_save(path, arrays=state(2), metadata={"step": 2})
    monkeypatch.undo()
    arrays, meta = checkpoint_load(path)
    assert meta == {"step": 1}
    np.testing.assert_array_equal(arrays["x"], state(1)["x"])
    assert not list(tmp_path.glob(".*.tmp"))


def test_damaged_or_foreign_checkpoint_is_refused(tmp_path):
    path = checkpoint_save(tmp_path / "ck.npz", arrays=state(3), metadata={"step": 3})
    with np.load(path) as data:
        payload = {k: data[k] for k in data.files}
    payload["x"] = payload["x"] + 1e-12   # a silently changed array
    with open(path, "wb") as f:
        np.savez(f, **payload)
    with pytest.raises(InputError, match="checksum"):
        checkpoint_load(path)
    other = tmp_path / "other.npz"
    np.savez(other, x=np.zeros(3))
    with pytest.raises(InputError, match="not a soilbin checkpoint"):
        checkpoint_load(other)
    junk = tmp_path / "junk.npz"
    junk.write_bytes(b"nonsense")
    with pytest.raises(InputError, match="not a soilbin checkpoint"):
        checkpoint_load(junk)
    with pytest.raises(InputError, match="no such"):
        checkpoint_load(tmp_path / "missing.npz")
    with pytest.raises(InputError, match="JSON"):
        checkpoint_save(tmp_path / "m.npz", arrays={}, metadata={"f": object()})


@pytest.mark.parametrize(("content", "says"), [
    (b"hello world, this is a text file\n", "not an .npz archive, or a damaged one"),
    (bytes(range(256)) * 4, "not an .npz archive, or a damaged one"),
    (b"", "empty file"),
    ("truncated", "not an .npz archive, or a damaged one"),
])
def test_a_file_that_is_no_npz_archive_is_refused_without_numpy_advice(tmp_path, content,
                                                                        says):
    """A text file or random bytes said "not a readable checkpoint (This file contains
    pickled (object) data. If you trust the file you can load it unsafely using the
    allow_pickle= keyword ...)": wrong, and a push towards unsafe loading."""
    path = tmp_path / "ck.npz"
    if content == "truncated":
        checkpoint_save(path, arrays=state(3), metadata={"step": 3})
        content = path.read_bytes()[:200]
    path.write_bytes(content)
    with pytest.raises(InputError) as info:
        checkpoint_load(path)
    assert str(info.value) == f"{path}: not a soilbin checkpoint ({says})"
    assert "pickle" not in str(info.value)


@pytest.mark.parametrize(("record", "says"), [
    (b"{not json", "not JSON"),
    (b"\xff\xfe", "not JSON"),
    (b"[1, 2]", "JSON list, not an object"),
    (b'{"format_version": 1, "checksum": ""}', "no 'metadata' object"),
])
def test_malformed_metadata_record_is_refused(tmp_path, record, says):
    path = tmp_path / "bad.npz"
    with open(path, "wb") as f:
        np.savez(f, x=np.zeros(2), __checkpoint_meta__=np.frombuffer(record, np.uint8))
    with pytest.raises(InputError, match=f"not a soilbin checkpoint .*{says}"):
        checkpoint_load(path)


def test_changed_metadata_is_refused(tmp_path):
    """The metadata (step, time, model fingerprint) is under a checksum too."""
    path = checkpoint_save(tmp_path / "ck.npz", arrays=state(3), metadata={"step": 3})
    with np.load(path) as data:
        payload = {k: data[k] for k in data.files}
    record = json.loads(payload["__checkpoint_meta__"].tobytes())
    record["metadata"]["step"] = 4
    payload["__checkpoint_meta__"] = np.frombuffer(json.dumps(record).encode(), np.uint8)
    with open(path, "wb") as f:
        np.savez(f, **payload)
    with pytest.raises(InputError, match="metadata checksum mismatch"):
        checkpoint_load(path)
    del record["metadata_checksum"]   # as written before 2026-12-25: arrays checked only
    payload["__checkpoint_meta__"] = np.frombuffer(json.dumps(record).encode(), np.uint8)
    with open(path, "wb") as f:
        np.savez(f, **payload)
    assert checkpoint_load(path)[1] == {"step": 4}


def test_a_new_run_in_the_same_folder_starts_a_fresh_series(tmp_path):
    """Two runs from time 0 into one folder listed 0, 0.1, 0, 0.1 (frames of both mixed);
    a run that goes on from a later time (next stage, resume) still appends."""
    for _ in range(2):
        series = VtkSeries(directory=tmp_path, name="particles")
        for step in (0, 100):
            series.write_particles(step=step, time=step * 1e-3, **particles(seed=step))
    assert PvdCollection(tmp_path / "particles.pvd").entries == [
        (0.0, "particles_00000000.vtu"), (0.1, "particles_00000100.vtu")]
    later = VtkSeries(directory=tmp_path, name="particles")
    later.write_particles(step=200, time=0.2, **particles(seed=2))
    assert [e[0] for e in PvdCollection(tmp_path / "particles.pvd").entries] == [0.0, 0.1, 0.2]


@pytest.mark.parametrize(("dataset", "says"), [
    ('<DataSet file="a.vtu"/>', "DataSet 0 has no 'timestep' attribute"),
    ('<DataSet timestep="0.0"/>', "DataSet 0 has no 'file' attribute"),
    ('<DataSet timestep="soon" file="a.vtu"/>', "DataSet 0 has timestep = 'soon'"),
])
def test_a_pvd_with_a_broken_dataset_is_refused_by_name(tmp_path, dataset, says):
    """A DataSet without timestep gave a raw TypeError."""
    path = tmp_path / "x.pvd"
    path.write_text(f"<VTKFile><Collection>{dataset}</Collection></VTKFile>")
    with pytest.raises(InputError) as info:
        PvdCollection(path)
    assert str(info.value).startswith(f"{path}: {says}")


@pytest.mark.parametrize(("change", "names"), [
    ({"positions": np.arange(120.0) * 0.1}, "'positions': shape (120,)"),
    ({"positions": np.zeros((40, 2))}, "'positions': shape (40, 2)"),
    ({"velocities": np.zeros((40, 2))}, "'velocities': shape (40, 2)"),
    ({"velocities": np.zeros(120)}, "'velocities': shape (120,)"),
])
def test_particle_positions_and_velocities_must_be_3_vectors(tmp_path, change, names):
    """Positions were reshaped to (-1, 3) and a velocity of 2 components was written."""
    with pytest.raises(InputError, match=r"allowed: \(n, 3\)") as info:
        vtk_write_particles(tmp_path / "p.vtu", **{**particles(), **change})
    assert names in str(info.value)
    assert not (tmp_path / "p.vtu").exists()
