"""Single IT245 rotary blade cutting elasto-plastic SPH soil (the study's section 8 case).

Runs the default scene of ``soilbin sph-cut`` at the tiny scale (20 mm particles) and
checks physical sanity at the end: the blade does work, plastic work only grows and stays
below the blade work, and the energy books balance. A duration that ends before the blade
reaches the soil (about 0.03 s) is refused.

    python examples/sph/single_blade_cut.py [DURATION_S]
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np

from soilbin.config import validate
from soilbin.errors import InputError
from soilbin.sph.cutting import run_cut
from soilbin.sph.scene import CutScene, build_cut, check_cut, scaled_scene


def tiny_scene(duration: float | str = 0.25) -> CutScene:
    """The tiny default scene run for ``duration`` [s] (a number or the command line's
    text) without VTK, validated: a bad duration is an
    :class:`~soilbin.errors.InputError`."""
    if isinstance(duration, str):
        try:
            duration = float(duration)
        except ValueError:
            raise InputError(f"DURATION_S = {duration!r}: must be a number of seconds, "
                             "e.g. 0.25") from None
    data = scaled_scene(CutScene(), scale="tiny").model_dump(mode="json")
    data["run"].update(duration=duration, vtk=False)
    scene = validate(CutScene, data, source="single_blade_cut.py DURATION_S")
    check_cut(scene)  # e.g. a duration shorter than the sample interval
    return scene


def blade_entry_time(scene: CutScene, setup) -> float:
    """First time [s] at which the blade's lowest point reaches the centres of the soil's
    top particle row, half a spacing below the surface (sampled every 0.1 ms over one
    turn; inf if never). Before it the blade touches no particle and does no work."""
    top_row = setup.surface - 0.5e-3 * scene.bin.spacing_mm
    turn = 2.0 * np.pi / abs(setup.blade.angular_speed)
    for time in np.arange(0.0, turn, 1e-4):
        if setup.blade.world_vertices(time)[:, 2].min() <= top_row:
            return float(time)
    return float("inf")


def main(duration: float | str = 0.25) -> dict:
    """Run the tiny scene for ``duration`` [s]; return the summary as a dict.

    A duration that ends before the blade reaches the soil is an
    :class:`~soilbin.errors.InputError` (the work checks would have nothing to check).
    """
    scene = tiny_scene(duration)
    setup = build_cut(scene)
    entry = blade_entry_time(scene, setup)
    if scene.run.duration < entry:
        raise InputError(f"DURATION_S = {scene.run.duration:g} s: the blade reaches the soil "
                         f"only at {entry:.4f} s in this scene; give a longer run (default "
                         "0.25 s)")
    with tempfile.TemporaryDirectory() as tmp:
        summary, series = run_cut(setup, scene=scene, out_dir=Path(tmp))
    wp = np.array(series.plastic_work)
    assert summary.blade_work_J > 0, "the blade did no work"
    assert np.all(np.diff(wp) >= -1e-9 * max(wp.max(), 1.0)), "plastic work decreased"
    assert 0 < summary.plastic_work_J <= summary.blade_work_J, "plastic work > blade work"
    assert summary.energy_balance_residual < 0.1, "energy books do not balance"
    print(f"blade work {summary.blade_work_J:.3g} J, plastic work "
          f"{summary.plastic_work_J:.3g} J, mean force {summary.mean_blade_force_N:.3g} N, "
          f"{summary.particles} particles, {summary.wall_s:.1f} s")
    return summary.as_dict()


if __name__ == "__main__":
    try:
        main(sys.argv[1] if len(sys.argv) > 1 else 0.25)
    except InputError as exc:
        print(f"single_blade_cut.py: error: {exc}", file=sys.stderr)
        sys.exit(2)
