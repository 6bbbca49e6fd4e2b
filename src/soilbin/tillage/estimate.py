"""Size and cost of a tillage run before running it (``soilbin till --estimate``).

Particle count from the bin volume at :data:`~soilbin.tillage.soil_bin.
SETTLED_SOLID_FRACTION_GUESS`; time step from the critical step of the mix (the grain
density scaled to the target bulk density at that fraction when one is set); steps =
settling (:data:`SETTLE_SIMULATED_S`, measured; none when the bin is saved in the cache
and will be reused) + the run; cost = sphere-steps / rate.
"""

from __future__ import annotations

import math

import numpy as np

SETTLE_SIMULATED_S = 2.5
"""Simulated time the three settle stages of a bin take [s] (measured: 2.35 s for the
tiny bin; the default bin, docs/validation.md). An estimate."""


def estimate_run(scene, *, rate: float, plan: dict | None = None,
                 cache_dir=None) -> dict:
    """Estimated particles, spheres, steps, sphere-steps and wall time of ``scene``.

    Parameters
    ----------
    scene : TillageScene
        The (scaled) scene, calibrated file resolved.
    rate : float
        Throughput assumed [sphere-steps/s].
    plan : dict, optional
        The scene's :func:`~soilbin.tillage.scene.check_scene` (made here when not given).
    cache_dir : path-like, optional
        Folder of saved bins: when the scene's bin is saved there, the run reuses it and
        no settling is counted (``bin`` says which; None: a fresh bin, settling counted).

    Returns
    -------
    dict
        JSON-ready: ``particles``, ``spheres``, ``time_step_s``, ``settle_steps`` (0 when
        the bin is cached), ``bin`` (``"cached (FILE)"`` or ``"fresh: settling counted"``),
        ``bin_cached``, ``run_steps``, ``sphere_steps``, ``estimated_wall_s`` (at ``rate``),
        ``estimated_wall_h``, ``rate_sphere_steps_per_s``, ``blades``, ``simulated_s``.

    Raises
    ------
    InputError
        ``rate`` not a positive, finite number.
    """
    from soilbin.errors import InputError

    if not (math.isfinite(rate) and rate > 0):
        raise InputError(f"--rate = {rate} sphere-steps/s: the assumed throughput must be a "
                         "positive, finite number (default 8e6)")
    from soilbin.dem.timestep import critical_time_step
    from soilbin.tillage.scene import check_scene
    from soilbin.tillage.soil_bin import (
        SETTLED_SOLID_FRACTION_GUESS,
        bin_particle_builder,
        bin_templates,
        estimated_particle_count,
        soil_bin_path,
    )

    config = scene.bin
    templates = bin_templates(config)
    w = np.asarray(config.mix.fractions, float)
    spheres_per = float(np.sum(w / w.sum() * np.array([t.sphere_count for t in templates])))
    count = estimated_particle_count(config)
    density = config.soil.density
    if config.target_bulk_density is not None:
        density = config.target_bulk_density / SETTLED_SOLID_FRACTION_GUESS
    ids = np.arange(len(templates))
    positions = np.array([[0.1 + 0.05 * k, 0.5 * config.width, 0.05]
                          for k in range(len(templates))])
    quats = np.tile([1.0, 0.0, 0.0, 0.0], (len(templates), 1))
    probe, _ = bin_particle_builder(config, density=density, template_ids=ids,
                                    positions=positions, quaternions=quats).finalize()
    dt = config.time_step_fraction * critical_time_step(probe).seconds
    plan = check_scene(scene) if plan is None else plan
    run_steps = int(math.ceil(plan["average_end"] / dt))
    saved = soil_bin_path(config, cache_dir=cache_dir)
    cached = saved is not None and saved.is_file()
    settle_steps = 0 if cached else int(math.ceil(SETTLE_SIMULATED_S / dt))
    spheres = int(round(count * spheres_per))
    sphere_steps = float(spheres) * (settle_steps + run_steps)
    return {"particles": count, "spheres": spheres, "time_step_s": dt,
            "settle_steps": settle_steps, "run_steps": run_steps,
            "simulated_s": plan["average_end"], "sphere_steps": sphere_steps,
            "rate_sphere_steps_per_s": rate, "estimated_wall_s": sphere_steps / rate,
            "estimated_wall_h": sphere_steps / rate / 3600.0,
            "blades": plan["roller"].blade_count,
            "bin_mm": [config.length_mm, config.width_mm, config.soil_height_mm],
            "bin_cached": cached,
            "bin": f"cached ({saved}: no settling)" if cached else (
                "fresh: settling counted" + ("" if cache_dir is not None else " (--no-cache)"))}
