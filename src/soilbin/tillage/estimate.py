"""Size and cost of a tillage run before running it (``soilbin till --estimate``).

Particle count from the bin volume at :data:`KEPT_SOLID_FRACTION`; time step from the
critical step of the mix (the grain density scaled to the target bulk density at
:data:`SETTLED_SOLID_FRACTION` when one is set, as the preparation scales it at the
fraction it measures); steps =
settling (none when the bin is saved in the cache and will be reused) + the run; cost =
sphere-steps / rate.

The settling is counted at its **caps**, an upper bound
(:func:`~soilbin.tillage.soil_bin.settle_stage_limits`): the fill stage until
``bin.settle.max_time``, each re-settle for ``bin.resettle_max_time`` (after the
strike-off, and after the density scaling when ``bin.target_bulk_density`` is set), in
whole settle checks (``bin.settle.check_interval``) as
:func:`soilbin.labtests.scene.run_until_settled` advances them. The settle criteria may
end a stage sooner (the tiny bin of the field scene settles in 1.35 s of its 4 s caps);
a bed of thousands of particles usually runs to the caps (a particle rattles somewhere).
The fill stage holds the ``overfill`` particles too (struck off after it).
"""

from __future__ import annotations

import math

import numpy as np

# Measured on the field scene's default-scale bin (950 x 200 x 160 mm, the study's
# particles; docs/validation.md, "Rotary tiller (DEM): field comparison"). The fill
# still places its particles at soil_bin.SETTLED_SOLID_FRACTION_GUESS (0.52): these
# only make the estimate match what the preparation gives.
SETTLED_SOLID_FRACTION = 0.577
"""Solid fraction inside the settled bed [-] (bulk density 1250.4 kg/m^3 over the scaled
grain density 2168.7 kg/m^3): the preparation scales the grain density to the target
bulk density at this fraction, so it sets the run's time step."""

KEPT_SOLID_FRACTION = 0.552
"""Solid volume of the particles kept by the strike-off over the nominal bin volume
(length x width x soil height) [-]: 14,979 particles, against 14,099 counted at 0.52.
Below :data:`SETTLED_SOLID_FRACTION`: the bed is looser at the walls."""


def _critical_step(config, *, density: float) -> float:
    """``time_step_fraction`` x the critical step of the mix at ``density`` [s] (one
    particle of each template: the critical step depends on the templates only)."""
    from soilbin.dem.timestep import critical_time_step
    from soilbin.tillage.soil_bin import bin_particle_builder, bin_templates

    templates = bin_templates(config)
    ids = np.arange(len(templates))
    positions = np.array([[0.1 + 0.05 * k, 0.5 * config.width, 0.05]
                          for k in range(len(templates))])
    quats = np.tile([1.0, 0.0, 0.0, 0.0], (len(templates), 1))
    probe, _ = bin_particle_builder(config, density=density, template_ids=ids,
                                    positions=positions, quaternions=quats).finalize()
    return config.time_step_fraction * critical_time_step(probe).seconds


def stage_steps(duration: float, *, dt: float, check_interval: float) -> int:
    """Time steps of a settle stage that runs ``duration`` [s] to its cap [-]: whole
    checks of ``round(check_interval / dt)`` steps until the time reaches the end
    (:func:`soilbin.labtests.scene.run_until_settled`, which may run past the cap by
    up to one check)."""
    chunk = max(1, int(round(check_interval / dt)))
    return chunk * max(0, int(math.ceil((duration - 0.5 * dt) / (chunk * dt) - 1e-9)))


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
        the bin is cached), ``settle_simulated_s`` (the settling counted: the sum of the
        stage caps, 0 when cached), ``settle`` (how it is counted, in words),
        ``settle_sphere_steps`` (the fill stage with its overfill particles), ``bin``
        (``"cached (FILE: no settling)"`` or ``"fresh: settling counted"``),
        ``bin_cached``, ``run_steps``, ``sphere_steps``, ``estimated_wall_s`` (at
        ``rate``), ``estimated_wall_h``, ``rate_sphere_steps_per_s``, ``blades``,
        ``simulated_s``, ``bin_mm``.

    Raises
    ------
    InputError
        ``rate`` not a positive, finite number.
    """
    from soilbin.errors import InputError

    if not (math.isfinite(rate) and rate > 0):
        raise InputError(f"--rate = {rate} sphere-steps/s: the assumed throughput must be a "
                         "positive, finite number (default 8e6)")
    from soilbin.tillage.scene import check_scene
    from soilbin.tillage.soil_bin import (
        bin_templates,
        estimated_particle_count,
        fill_particle_count,
        settle_stage_limits,
        soil_bin_path,
        template_count_shares,
    )

    config = scene.bin
    templates = bin_templates(config)
    shares, _ = template_count_shares(config)
    spheres_per = float(np.sum(shares * np.array([t.sphere_count for t in templates])))
    count = estimated_particle_count(config, solid_fraction=KEPT_SOLID_FRACTION)
    density = config.soil.density
    if config.target_bulk_density is not None:
        density = config.target_bulk_density / SETTLED_SOLID_FRACTION
    dt = _critical_step(config, density=density)
    plan = check_scene(scene) if plan is None else plan
    run_steps = int(math.ceil(plan["average_end"] / dt))
    saved = soil_bin_path(config, cache_dir=cache_dir)
    cached = saved is not None and saved.is_file()
    spheres = int(round(count * spheres_per))
    settle_steps, settle_s, settle_sphere_steps = 0, 0.0, 0.0
    limits = settle_stage_limits(config)
    if not cached:
        # the fill and the strike-off's re-settle at the particles' own density, the last
        # re-settle (a target bulk density) at the scaled one, as the run
        dt_grain = _critical_step(config, density=config.soil.density)
        fill_spheres = float(round(fill_particle_count(config) * spheres_per))
        for k, (name, cap) in enumerate(limits):
            step = dt if name == "at target density" else dt_grain
            n = stage_steps(cap, dt=step, check_interval=config.settle.check_interval)
            settle_steps += n
            settle_s += n * step
            settle_sphere_steps += (fill_spheres if k == 0 else float(spheres)) * n
    sphere_steps = float(spheres) * run_steps + settle_sphere_steps
    caps = " + ".join(f"{name} {cap:.4g} s" for name, cap in limits)
    settle = ("none: the cached bin is reused" if cached else
              f"at most {settle_s:.4g} s simulated, the stages' caps ({caps}; "
              "bin.settle.max_time, bin.resettle_max_time) in whole settle checks: an "
              "upper bound, the settle criteria may end a stage sooner")
    return {"particles": count, "spheres": spheres, "time_step_s": dt,
            "settle_steps": settle_steps, "settle_simulated_s": settle_s, "settle": settle,
            "settle_sphere_steps": settle_sphere_steps,
            "run_steps": run_steps,
            "simulated_s": plan["average_end"], "sphere_steps": sphere_steps,
            "rate_sphere_steps_per_s": rate, "estimated_wall_s": sphere_steps / rate,
            "estimated_wall_h": sphere_steps / rate / 3600.0,
            "blades": plan["roller"].blade_count,
            "bin_mm": [config.length_mm, config.width_mm, config.soil_height_mm],
            "bin_cached": cached,
            "bin": f"cached ({saved}: no settling)" if cached else (
                "fresh: settling counted" + ("" if cache_dir is not None else " (--no-cache)"))}
