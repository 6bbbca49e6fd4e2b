"""Save a DemState to a checkpoint and restart from it, bit for bit.

Everything the next step reads is stored: positions, velocities, forces, clump poses,
the Verlet list with its contact history, and each mesh's candidates and contact
history. A run restarted from a checkpoint therefore continues exactly as the
uninterrupted run would (tested). Files are written atomically and verified on load
(:mod:`soilbin.dem.checkpoint`).
"""

from __future__ import annotations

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


def model_fingerprint(model) -> dict:
    """Counts that a checkpoint must match to be loaded into ``model``."""
    return {"particles": model.particle_count, "clumps": model.clump_count,
            "walls": model.wall_count, "meshes": model.mesh_count,
            "materials": [m.name for m in model.materials]}


def state_save(path: str | Path, model, state: DemState, *, metadata: dict | None = None) -> Path:
    """Write ``state`` to the checkpoint file ``path`` (atomically); return the path."""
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
        If the file is damaged or belongs to a different scene.
    """
    arrays, meta = checkpoint_load(path)
    if meta.get("model") != model_fingerprint(model):
        raise InputError(f"{path}: checkpoint of a different scene ({meta.get('model')}); "
                         f"this scene is {model_fingerprint(model)}")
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
