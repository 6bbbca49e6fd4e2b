"""Save a DemState to a checkpoint and restart from it, bit for bit.

Everything the next step reads is stored: positions, velocities, forces, clump poses,
the Verlet list with its contact history, and each mesh's candidates and contact
history. A run restarted from a checkpoint therefore continues exactly as the
uninterrupted run would (tested). Files are written atomically and verified on load
(:mod:`soilbin.dem.checkpoint`), and a load refuses a checkpoint of another scene
(:func:`model_fingerprint`, compared to 9 significant digits).
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np

from soilbin.dem.checkpoint import checkpoint_load, checkpoint_save
from soilbin.dem.state import DemState, NeighborList
from soilbin.errors import InputError

_STATE_ARRAYS = ("position", "velocity", "angular_velocity", "force", "torque", "wall_history",
                 "clump_position", "clump_velocity", "clump_quaternion", "clump_momentum")
# Files written before 2026-12-22 hold the history in rows, (n, slots, width), and lack
# "history_start"; those before 2026-12-21 also hold a scratch "partner" of shape
# (n, slots, 6). Both still load. Files before 2026-12-24 also hold a "mirror" (n, slots),
# which the list no longer keeps; it is not read.
_NEIGHBOR_ARRAYS = ("index", "count", "owned", "history_start", "partner", "history",
                    "position_at_build")
_ROW_NEIGHBOR_ARRAYS = ("index", "count", "owned", "history", "position_at_build")


# Beyond the counts, what a checkpoint's scene must share with the one it is loaded into:
# (the name an error gives it, the model's arrays). Walls and meshes are left out: only
# their counts must match (the stored history is kept per wall and per mesh).
_DIGESTS = (
    ("sphere radii", ("radius",)),
    ("sphere masses or inertias", ("mass", "inertia", "inv_mass", "inv_inertia",
                                   "gravity_mass")),
    ("sphere materials", ("material",)),
    ("clump membership", ("body", "clump_sphere_start", "clump_sphere_index",
                          "clump_template", "clump_body_offset")),
    ("clump masses or inertias", ("clump_mass", "clump_inertia")),
    ("contact-pair parameters", ("pair_table", "normal_model", "rolling_model", "no_pull")),
)


def _digest(model, names) -> str:
    h = hashlib.sha256()
    for name in names:
        value = getattr(model, name)
        a = np.asarray(() if value is None else value)
        if a.dtype.kind == "f":
            # 30 of the 52 mantissa bits (9 digits): the same scene rebuilt on another
            # machine may differ in the last bits (an eigen-decomposition) yet still loads,
            # unless a value sits on a rounding edge (odds ~1e-7 per value differing); then
            # it is refused as another scene, the safe side (a soil bin is made afresh)
            mantissa, exponent = np.frexp(a.astype(np.float64))
            a = np.ldexp(np.round(np.ldexp(mantissa, 30)), exponent - 30)
        else:
            a = a.astype(np.int64)
        h.update(f"{name}{a.shape}".encode())
        h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()[:16]


def model_fingerprint(model) -> dict:
    """What a checkpoint must match to be loaded into ``model``: the counts, the material
    names, and digests of the particle arrays and contact-pair parameters (``digest``)."""
    return {"particles": model.particle_count, "clumps": model.clump_count,
            "walls": model.wall_count, "meshes": model.mesh_count,
            "materials": [m.name for m in model.materials],
            "digest": {what: _digest(model, names) for what, names in _DIGESTS}}


def _scene_differences(saved, model) -> list[str]:
    """What differs between the fingerprint ``saved`` and ``model`` (empty: the same)."""
    if not isinstance(saved, dict):
        return [f"no model fingerprint ({saved!r})"]
    this = model_fingerprint(model)
    differ = [f"{key}: checkpoint {saved.get(key)}, this scene {this[key]}" for key in this
              if key != "digest" and saved.get(key) != this[key]]
    # files written before 2026-12-25 hold no digest: checked on the counts and names only
    digest = saved.get("digest", this["digest"])
    if not isinstance(digest, dict):
        return differ + [f"digest {digest!r}"]
    return differ + [f"{what} differ" for what in this["digest"]
                     if digest.get(what) != this["digest"][what]]


# metadata keys state_save writes itself (a caller's own of these names is refused)
_OWN_METADATA = ("time", "step", "forces_current", "model", "neighbor_skin",
                 "neighbor_builds")


def state_save(path: str | Path, model, state: DemState, *, metadata: dict | None = None) -> Path:
    """Write ``state`` to the checkpoint file ``path`` (atomically); return the path.

    ``metadata`` (JSON-serialisable) is stored beside the state's own keys and comes
    back from :func:`state_load`; keys named as those (time, step, forces_current,
    model, neighbor_skin, neighbor_builds) are refused with an InputError.
    """
    clash = [k for k in (metadata or {}) if k in _OWN_METADATA]
    if clash:
        raise InputError(f"state_save metadata: key(s) {', '.join(map(repr, clash))} are "
                         f"the checkpoint's own ({', '.join(_OWN_METADATA)}); use other "
                         "names")
    arrays = {f"state_{k}": getattr(state, k) for k in _STATE_ARRAYS}
    if state.neighbors is not None:
        arrays.update({f"nbr_{k}": getattr(state.neighbors, k) for k in _NEIGHBOR_ARRAYS})
    if state.meshes is not None:
        arrays.update({f"mesh_{k}": v for k, v in state.meshes.arrays().items()})
    meta = {"time": state.time, "step": state.step, "forces_current": state.forces_current,
            "model": model_fingerprint(model), **(metadata or {})}
    if state.neighbors is not None:
        meta["neighbor_skin"] = state.neighbors.skin
        meta["neighbor_builds"] = state.neighbors.builds
    return checkpoint_save(path, arrays=arrays, metadata=meta)


def state_load(path: str | Path, model) -> tuple[DemState, dict]:
    """Read a checkpoint written by :func:`state_save` for ``model``.

    Returns
    -------
    state : DemState
    metadata : dict

    Raises
    ------
    InputError
        If the file is damaged, is not a state checkpoint, or belongs to a different
        scene: other counts or material names, or (files written from 2026-12-25 on) other
        sphere radii, masses, materials, clump membership or contact-pair parameters.
        Older files, without those digests, are checked on the counts and names only.
    """
    arrays, meta = checkpoint_load(path)
    missing = [k for k in ("model", "time", "step", "forces_current") if k not in meta]
    missing += [f"state_{k}" for k in _STATE_ARRAYS if f"state_{k}" not in arrays]
    if missing:
        raise InputError(f"{path}: not a soilbin DEM state checkpoint (no "
                         f"{', '.join(missing[:3])}{', ...' if len(missing) > 3 else ''}); "
                         f"write one with soilbin.dem.restart.state_save")
    differ = _scene_differences(meta["model"], model)
    if differ:
        raise InputError(f"{path}: checkpoint of a different scene: {'; '.join(differ)}")
    state = DemState(**{k: arrays[f"state_{k}"].copy() for k in _STATE_ARRAYS},
                     time=float(meta["time"]), step=int(meta["step"]),
                     forces_current=bool(meta["forces_current"]))
    if "nbr_index" in arrays:
        skin, builds = float(meta["neighbor_skin"]), int(meta["neighbor_builds"])
        if "nbr_history_start" in arrays:
            state.neighbors = NeighborList(
                **{k: arrays[f"nbr_{k}"].copy() for k in _NEIGHBOR_ARRAYS}, skin=skin,
                builds=builds)
        else:  # an older file: history in rows
            state.neighbors = NeighborList.from_rows(
                **{k: arrays[f"nbr_{k}"].copy() for k in _ROW_NEIGHBOR_ARRAYS}, skin=skin,
                builds=builds)
    mesh_arrays = {k[len("mesh_"):]: v for k, v in arrays.items() if k.startswith("mesh_")}
    if mesh_arrays:
        from soilbin.dem.geometry import MeshContactSet

        width = state.wall_history.shape[2]
        state.meshes = MeshContactSet(model.meshes, model.particle_count, width)
        state.meshes.restore({k: np.asarray(v) for k, v in mesh_arrays.items()})
    return state, meta
