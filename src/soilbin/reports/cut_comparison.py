"""DEM and SPH side by side: one blade cut by both methods, on one time base.

Reads the output folders that ``soilbin till`` (DEM, :mod:`soilbin.tillage.simulation`)
and ``soilbin sph-cut`` (SPH, :mod:`soilbin.sph.cutting`) write, into one
:class:`CutRun` per method (SI units), resamples both onto one uniform time base
(:func:`common_time_base`, :func:`resample`), and builds the comparison
(:func:`compare_runs` -> :class:`CutComparison`): a table of force, work, energy and
layer-speed figures per method with the ratio DEM/SPH, a figure, and the resampled
series. Everything written is written atomically (:mod:`soilbin.atomic`).

What is compared (frame of both rooms: x travel, y across, z up; the force is the
force of the soil **on** the blade):

* **Force** ``F`` [N], shape (s, 3). DEM: the sum over the roller's meshes
  (``-cutting_resistance_N``, ``lateral_force_N``, ``vertical_force_N`` of
  ``timeseries.csv``); these are means over each sample interval and are placed at the
  interval midpoints. SPH: ``blade_force_{x,y,z}_N``, the instantaneous force at each
  sample. **Cutting resistance** ``R_x = -F_x``.
* **Drive torque** ``M`` [N m], shape (s,): the torque the shaft must supply about the
  rotation axis, ``M = -sign(omega) T_y`` for the soil's torque ``T`` on the tool about
  the axis point (positive when the soil brakes the rotation). DEM: ``torque_Nm`` of
  ``timeseries.csv`` (whole roller, interval means, at the midpoints); SPH:
  ``-blade_torque_y_Nm`` (``sph-cut`` turns the blade forward, ``omega >= 0``, about +y
  through the frame origin, the axis point).
* **Blade work** ``W`` [J], cumulative work of the tool on the soil. SPH:
  ``blade_work_J`` (``sum F . v_blade dt``, translation and rotation). DEM: the drive
  energy ``energy_J`` (rotation, ``sum M |omega| dt``) plus the traction work
  ``sum traction_power_W x interval`` (translation, ``-F . v_axis``): the same quantity.
* **Energies** [J]: DEM ``drive_energy`` (rotation only; the DEM run records no
  dissipation); SPH ``plastic_work`` (the study's "internal energy"),
  ``kinetic_energy``, ``elastic_energy``, ``total_energy``.
* **Layer speeds** [m/s]: mean and largest speed of the soil of the top, middle and
  deep thirds of the working depth in the blade's path, and the speed of one tracked
  particle per layer (``soil_motion.csv`` / the ``layer_*`` columns of the SPH
  ``timeseries.csv``).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field, fields, replace
from pathlib import Path

import numpy as np

from soilbin.errors import InputError
from soilbin.strict_json import finite_json, json_text
from soilbin.tables import read_columns_csv

LAYERS = ("top", "middle", "deep")
METHODS = ("DEM", "SPH")

CONTACT_FRACTION = 0.01
"""A sample is "in contact" when the force magnitude exceeds this fraction of the
method's peak on the common time base [-] (excludes the DEM's rattling particles and
the SPH penalty's first touches from the contact means)."""

DECAY_FRACTION = 0.1
"""A layer's speed has "decayed" at the first time after its peak when its mean speed
is at most this fraction of the peak [-]."""


# -- reading the two rooms' outputs -------------------------------------------------------

@dataclass(frozen=True)
class CutRun:
    """One method's cut, read back from its output folder (SI units).

    Attributes
    ----------
    method : {"DEM", "SPH"}
        Which room wrote it.
    folder : str
        The output folder.
    load_time : ndarray of shape (s,)
        Times at which ``force`` holds [s] (DEM: midpoints of the sample intervals;
        SPH: the sample instants).
    force : ndarray of shape (s, 3)
        Force of the soil on the blade (the DEM: on the whole roller) [N].
    torque : ndarray of shape (s,)
        Drive torque about the rotation axis at ``load_time`` [N m] (module docstring).
    time : ndarray of shape (k,)
        Sample instants of the cumulative and soil quantities [s].
    blade_work : ndarray of shape (k,)
        Cumulative work of the tool on the soil [J].
    energies : dict of str -> ndarray of shape (k,)
        Other energies of the run [J] (module docstring).
    layer_mean_speed, layer_max_speed, tracked_speed : dict of str -> ndarray (k,)
        Per layer (top, middle, deep) [m/s].
    summary : dict
        The run's ``summary.json``.
    scene : dict
        The run's ``scene.json`` (the scene as run) where it wrote one, else empty.
    """

    method: str
    folder: str
    load_time: np.ndarray
    force: np.ndarray
    torque: np.ndarray
    time: np.ndarray
    blade_work: np.ndarray
    energies: dict
    layer_mean_speed: dict
    layer_max_speed: dict
    tracked_speed: dict
    summary: dict
    scene: dict = field(default_factory=dict)

    @property
    def cutting_resistance(self) -> np.ndarray:
        """``R_x = -F_x`` [N], shape (s,)."""
        return -self.force[:, 0]

    @property
    def force_magnitude(self) -> np.ndarray:
        """``|F|`` [N], shape (s,)."""
        return np.sqrt(np.sum(self.force**2, axis=1))


def _folder(folder: str | Path, *, command: str) -> Path:
    path = Path(folder)
    if not path.is_dir():
        what = "does not exist" if not path.exists() else "is not a folder"
        raise InputError(f"{command} output folder {str(path)!r} {what}: give the --out "
                         f"folder of a `soilbin {command}` run")
    return path


def _read_table(path: Path, *, command: str, required: tuple[str, ...]
                ) -> dict[str, np.ndarray]:
    """Read a header + float-rows CSV (the format both rooms write) into columns.

    The ``required`` columns must all be finite and ``time_s`` must increase: the first
    value that is not is refused, naming the file, its line (the header is line 1) and
    the column."""
    if not path.is_file():
        raise InputError(f"{str(path)!r} is missing: the folder is not the output of a "
                         f"finished `soilbin {command}` run")
    columns = read_columns_csv(path, what=f"a `soilbin {command}` table")
    missing = [name for name in required if name not in columns]
    if missing:
        raise InputError(f"{str(path)!r} has no column {missing[0]!r}"
                         f"{f' (and {len(missing) - 1} more)' if len(missing) > 1 else ''}: "
                         f"it is not a `soilbin {command}` time series (DEM and SPH folders "
                         "swapped?)")
    if len(columns["time_s"]) < 2:
        raise InputError(f"{str(path)!r} holds {len(columns['time_s'])} sample(s): at least "
                         "2 are needed")
    # a NaN would pass every later step and come out as a plausible table (no sample
    # "in contact" when the peak is NaN): refused here, where the file and line are known
    for name in required:
        bad = np.flatnonzero(~np.isfinite(columns[name]))
        if len(bad):
            k = int(bad[0])
            raise InputError(
                f"{str(path)!r} line {k + 2} (sample {k + 1}), column {name!r}: "
                f"{float(columns[name][k])} is not a finite number"
                f"{f' ({len(bad)} such values in the column)' if len(bad) > 1 else ''}: "
                f"every value of a `soilbin {command}` table must be finite (a diverged or "
                "damaged run?)")
    t = columns["time_s"]
    back = np.flatnonzero(np.diff(t) <= 0)
    if len(back):
        k = int(back[0]) + 1
        raise InputError(
            f"{str(path)!r} line {k + 2} (sample {k + 1}): time_s = {t[k]:.9g} s is not "
            f"after the {t[k - 1]:.9g} s of line {k + 1}: the sample times of a "
            f"`soilbin {command}` table must increase (two runs written into one file?)")
    return columns


def _read_summary(path: Path, *, command: str) -> dict:
    if not path.is_file():
        raise InputError(f"{str(path)!r} is missing: the folder is not the output of a "
                         f"finished `soilbin {command}` run")
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise InputError(f"{str(path)!r} is not valid JSON: {exc}") from None
    if not isinstance(data, dict):
        raise InputError(f"{str(path)!r} holds a JSON {_json_kind(data)} where a JSON "
                         f"object is expected: it is not the {path.name} of a "
                         f"`soilbin {command}` run")
    if data.get("interrupted"):  # its series stop early and it has no means
        at = data.get("interrupted_at_s")
        when = f" at t = {at:.4g} s" if isinstance(at, (int, float)) else ""
        raise InputError(f"{str(path)!r}: the `soilbin {command}` run was interrupted"
                         f"{when}; compare finished runs (run it again to the end)")
    return data


def _json_kind(value) -> str:
    return {list: "list", str: "string", bool: "boolean", type(None): "null"}.get(
        type(value), "number")


DEM_LOAD_COLUMNS = ("time_s", "cutting_resistance_N", "lateral_force_N", "vertical_force_N",
                    "torque_Nm", "energy_J", "traction_power_W")
DEM_SOIL_COLUMNS = ("time_s",) + tuple(f"{k}_{q}_m_per_s" for k in LAYERS
                                       for q in ("mean_speed", "max_speed", "tracked_speed"))
SPH_COLUMNS = ("time_s", "blade_force_x_N", "blade_force_y_N", "blade_force_z_N",
               "blade_torque_y_Nm",
               "kinetic_energy_J", "elastic_energy_J", "plastic_work_J", "blade_work_J",
               "total_energy_J") + tuple(f"{q}_{k}_m_per_s" for k in LAYERS
                                         for q in ("layer_mean_speed", "layer_max_speed",
                                                   "tracked_speed"))


def read_dem_run(folder: str | Path) -> CutRun:
    """Read the output folder of ``soilbin till`` (``timeseries.csv``,
    ``soil_motion.csv``, ``summary.json``).

    The loads of ``timeseries.csv`` are interval means stamped at the interval ends; they
    are placed at the interval midpoints (the first interval starts at t = 0). The blade
    work is the drive energy plus the traction work, both from t = 0 (module docstring).

    Raises
    ------
    InputError
        Missing folder or file, a table without the DEM columns, a non-finite value in
        one of them or sample times that do not increase (the message names the file, the
        line and the column), a ``summary.json`` or ``scene.json`` that is not a JSON
        object (the message names the folder or file).
    """
    path = _folder(folder, command="till")
    loads = _read_table(path / "timeseries.csv", command="till", required=DEM_LOAD_COLUMNS)
    soil = _read_table(path / "soil_motion.csv", command="till", required=DEM_SOIL_COLUMNS)
    summary = _read_summary(path / "summary.json", command="till")
    scene = _read_scene(path, command="till")
    t = loads["time_s"]
    interval = np.diff(np.concatenate([[0.0], t]))
    force = np.column_stack([-loads["cutting_resistance_N"], loads["lateral_force_N"],
                             loads["vertical_force_N"]])
    traction_work = np.cumsum(loads["traction_power_W"] * interval)
    ts = soil["time_s"]
    if len(ts) != len(t) or not np.allclose(ts, t, rtol=0, atol=1e-9):
        raise InputError(f"{str(path / 'soil_motion.csv')!r} and timeseries.csv have "
                         "different sample times: not from the same run")
    return CutRun(
        method="DEM", folder=str(path), load_time=t - 0.5 * interval, force=force,
        torque=loads["torque_Nm"].copy(), time=t,
        blade_work=loads["energy_J"] + traction_work,
        energies={"drive_energy": loads["energy_J"].copy(),
                  "traction_work": traction_work},
        layer_mean_speed={k: soil[f"{k}_mean_speed_m_per_s"] for k in LAYERS},
        layer_max_speed={k: soil[f"{k}_max_speed_m_per_s"] for k in LAYERS},
        tracked_speed={k: soil[f"{k}_tracked_speed_m_per_s"] for k in LAYERS},
        summary=summary, scene=scene)


def _read_scene(path: Path, *, command: str) -> dict:
    """A run folder's ``scene.json`` (the scene as run), or ``{}``: folders of older
    versions have none, and the comparison does without."""
    scene = path / "scene.json"
    return _read_summary(scene, command=command) if scene.is_file() else {}


def read_sph_run(folder: str | Path) -> CutRun:
    """Read the output folder of ``soilbin sph-cut`` (``timeseries.csv``,
    ``summary.json``).

    Raises
    ------
    InputError
        Missing folder or file, a table without the SPH columns, a non-finite value in
        one of them or sample times that do not increase, a ``summary.json`` or
        ``scene.json`` that is not a JSON object (as :func:`read_dem_run`).
    """
    path = _folder(folder, command="sph-cut")
    cols = _read_table(path / "timeseries.csv", command="sph-cut", required=SPH_COLUMNS)
    summary = _read_summary(path / "summary.json", command="sph-cut")
    scene = _read_scene(path, command="sph-cut")
    t = cols["time_s"]
    return CutRun(
        method="SPH", folder=str(path), load_time=t,
        force=np.column_stack([cols["blade_force_x_N"], cols["blade_force_y_N"],
                               cols["blade_force_z_N"]]),
        torque=-cols["blade_torque_y_Nm"], time=t, blade_work=cols["blade_work_J"],
        energies={"plastic_work": cols["plastic_work_J"],
                  "kinetic_energy": cols["kinetic_energy_J"],
                  "elastic_energy": cols["elastic_energy_J"],
                  "total_energy": cols["total_energy_J"]},
        layer_mean_speed={k: cols[f"layer_mean_speed_{k}_m_per_s"] for k in LAYERS},
        layer_max_speed={k: cols[f"layer_max_speed_{k}_m_per_s"] for k in LAYERS},
        tracked_speed={k: cols[f"tracked_speed_{k}_m_per_s"] for k in LAYERS},
        summary=summary, scene=scene)


# -- one time base --------------------------------------------------------------------------

MAX_SAMPLES = 1_000_000
"""Most samples of the common time base (a finer --interval would only exhaust the
memory: the runs' own samples are far coarser) [-]."""


def check_interval(interval: float) -> None:
    """Refuse an ``interval`` (``--interval``, [s]) that is not a positive, finite number:
    checked before any run or file is touched (its limits from the runs are checked by
    :func:`common_time_base`)."""
    if not (math.isfinite(interval) and interval > 0):
        raise InputError(f"--interval = {interval} s: must be a positive, finite number "
                         "of seconds")


def common_time_base(runs: list[CutRun], *, interval: float | None = None) -> np.ndarray:
    """A uniform time base inside every run's load and soil sample times.

    Parameters
    ----------
    runs : list of CutRun
        The runs to be compared.
    interval : float or None
        Spacing [s]; None: the coarsest median sample interval of the runs.

    Returns
    -------
    ndarray of shape (n,)
        ``t0 + k * interval`` for ``t0`` the latest first sample and up to the earliest
        last sample of all the runs' series [s].

    Raises
    ------
    InputError
        The runs share no time span; ``interval`` (``--interval``) is not a positive,
        finite number, is longer than the shared span, or gives more than
        :data:`MAX_SAMPLES` samples.
    """
    t0 = max(max(r.load_time[0], r.time[0]) for r in runs)
    t1 = min(min(r.load_time[-1], r.time[-1]) for r in runs)
    if not t1 > t0:
        raise InputError(f"the runs share no time span (the latest first sample is at "
                         f"{t0:.4g} s, the earliest last sample at {t1:.4g} s): compare runs "
                         "of the same scene")
    span = t1 - t0
    if interval is not None:
        check_interval(interval)
        if interval > span:
            raise InputError(f"--interval = {interval:g} s: longer than the span the runs "
                             f"share ({t0:.4g} .. {t1:.4g} s, {span:.4g} s); give at most "
                             f"{span:.4g} s")
        if span / interval + 1 > MAX_SAMPLES:
            raise InputError(f"--interval = {interval:g} s: {span:.4g} s would give "
                             f"{span / interval:.3g} samples, more than {MAX_SAMPLES:,}; "
                             f"give at least {span / (MAX_SAMPLES - 1):.3g} s")
    else:
        interval = max(max(float(np.median(np.diff(r.time))),
                           float(np.median(np.diff(r.load_time)))) for r in runs)
        interval = min(interval, span)  # both runs' samples coarser than their overlap
    count = int(math.floor(span / interval + 1e-9)) + 1
    return t0 + interval * np.arange(count)


def resample(time: np.ndarray, values: np.ndarray, base: np.ndarray) -> np.ndarray:
    """Linear interpolation of ``values`` sampled at ``time`` onto ``base``.

    Parameters
    ----------
    time : ndarray of shape (s,)
        Increasing sample times [s].
    values : ndarray of shape (s,) or (s, m)
        Samples (any unit).
    base : ndarray of shape (n,)
        Target times [s], inside ``[time[0], time[-1]]``.

    Returns
    -------
    ndarray of shape (n,) or (n, m)
        Exact for a series linear in time.

    Examples
    --------
    >>> import numpy as np
    >>> resample(np.array([0.0, 1.0, 3.0]), 2.0 * np.array([0.0, 1.0, 3.0]) + 1.0,
    ...          np.array([0.5, 2.0]))
    array([2., 5.])
    """
    time = np.asarray(time, float)
    values = np.asarray(values, float)
    if np.any(np.diff(time) <= 0):
        raise InputError("sample times must increase")
    if values.ndim == 1:
        return np.interp(base, time, values)
    return np.column_stack([np.interp(base, time, values[:, j])
                            for j in range(values.shape[1])])


def resampled_columns(run: CutRun, base: np.ndarray) -> dict[str, np.ndarray]:
    """The run's series on ``base``: force, resistance, work, energies, layer speeds."""
    f = resample(run.load_time, run.force, base)
    cols = {"force_x_N": f[:, 0], "force_y_N": f[:, 1], "force_z_N": f[:, 2],
            "force_magnitude_N": np.sqrt(np.sum(f**2, axis=1)),
            "cutting_resistance_N": -f[:, 0],
            "torque_Nm": resample(run.load_time, run.torque, base),
            "blade_work_J": resample(run.time, run.blade_work, base)}
    for name, values in run.energies.items():
        cols[f"{name}_J"] = resample(run.time, values, base)
    for k in LAYERS:
        cols[f"{k}_mean_speed_m_per_s"] = resample(run.time, run.layer_mean_speed[k], base)
        cols[f"{k}_max_speed_m_per_s"] = resample(run.time, run.layer_max_speed[k], base)
        cols[f"{k}_tracked_speed_m_per_s"] = resample(run.time, run.tracked_speed[k], base)
    return cols


# -- what makes the two runs hard to compare ------------------------------------------------

DURATION_TOLERANCE = 0.02
"""Relative difference of the simulated durations above which the runs are reported
as different [-] (the example scenes: 0.5555 against 0.556 s)."""

KINEMATICS_TOLERANCE = 1e-3
"""Relative difference of a kinematic setting (speed, rotation, depth) above which the
runs are reported as different [-]."""

SOIL_HEIGHT_TOLERANCE = 0.05
"""Relative difference of the DEM's settled surface height and the SPH block height
above which the runs are reported as different [-] (the DEM bed settles a little)."""


POSE_TOLERANCE_MM = 0.5
"""Difference of the axis start positions above which the runs are reported as
different [mm]."""

ANGLE_TOLERANCE_DEG = 0.1
"""Difference of the tip start angles (modulo 360 degrees) above which the runs are
reported as different [deg]."""


def _section(data, key: str) -> dict:
    """``data[key]`` where both are JSON objects, else ``{}`` (not recorded)."""
    value = data.get(key) if isinstance(data, dict) else None
    return value if isinstance(value, dict) else {}


def _number(value) -> float | None:
    ok = isinstance(value, int | float) and not isinstance(value, bool)
    return float(value) if ok and math.isfinite(value) else None


def blade_name(run: CutRun) -> str:
    """The run's blade from its ``scene.json``: ``"IT245"``, ``"IT225"`` or ``"STL
    <file name>"`` (DEM ``roller.blade`` / ``roller.blade_stl_path``, SPH ``blade.type`` /
    ``blade.stl_path``); ``""`` where the folder records none."""
    if run.method == "DEM":
        section = _section(run.scene, "roller")
        kind, stl = section.get("blade"), section.get("blade_stl_path")
    else:
        section = _section(run.scene, "blade")
        kind, stl = section.get("type"), section.get("stl_path")
    if not isinstance(kind, str) or not kind:
        return ""
    if kind == "stl" and isinstance(stl, str) and stl:
        return f"STL {Path(stl).name}"
    return kind


def dem_direction(run: CutRun) -> str:
    """The DEM run's rotation direction (``summary.json``, else ``scene.json``
    ``kinematics.direction``); ``""`` where neither records it."""
    value = run.summary.get("direction")
    if not isinstance(value, str):
        value = _section(run.scene, "kinematics").get("direction")
    return value if isinstance(value, str) else ""


def _blade_touched(run: CutRun) -> bool:
    """Whether the run's blade had a load: its summary's ``blade_touched_soil`` where it
    has one (both rooms write it), else any nonzero force sample."""
    flag = run.summary.get("blade_touched_soil")
    if isinstance(flag, bool):
        return flag
    return bool(np.any(run.force_magnitude > 0))


def _differs(a, b, *, rel: float) -> bool:
    if not all(isinstance(v, int | float) and math.isfinite(v) for v in (a, b)):
        return False  # not recorded by one of the runs: nothing to compare
    return abs(a - b) > rel * max(abs(a), abs(b), 1e-12)


def comparison_warnings(dem: CutRun, sph: CutRun) -> list[str]:
    """Why a comparison of ``dem`` and ``sph`` may mislead, one sentence each.

    A blade that never touched the soil; simulated durations more than
    :data:`DURATION_TOLERANCE` apart; a forward speed, rotation speed or working depth
    that differs (the DEM ``summary.json`` against the SPH ``scene.json``); a DEM settled
    surface more than :data:`SOIL_HEIGHT_TOLERANCE` off the SPH block height; a bin
    length or width that differs by as much (both ``scene.json``; a DEM folder of an
    older version has none, and then they are not compared); a different blade
    (:func:`blade_name`); a DEM roller of more than one blade; a DEM run turning in
    reverse (``sph-cut`` always turns forward); an axis start x more than
    :data:`POSE_TOLERANCE_MM` or a tip start angle more than :data:`ANGLE_TOLERANCE_DEG`
    apart (both ``scene.json``, where both give one: a DEM scene without
    ``placement.axis_start_x_mm`` places the axis itself).
    """
    out = []
    for run in (dem, sph):
        if not _blade_touched(run):
            out.append(f"the {run.method} run's blade never touched the soil ({run.folder}): "
                       "its loads and works are zero")
    a, b = dem.summary.get("simulated_s"), sph.summary.get("simulated_s")
    if _differs(a, b, rel=DURATION_TOLERANCE):
        out.append(f"the runs simulate different durations: DEM {a:.4g} s, SPH {b:.4g} s "
                   "(only the shared span is compared)")
    kin = _section(sph.scene, "kinematics")
    for key, unit in (("forward_speed_m_per_h", "m/h"), ("rotation_rpm", "r/min"),
                      ("depth_mm", "mm")):
        a, b = dem.summary.get(key), kin.get(key)
        if _differs(a, b, rel=KINEMATICS_TOLERANCE):
            out.append(f"the runs differ in kinematics {key}: DEM {a:g} {unit}, SPH {b:g} "
                       f"{unit}")
    a = _section(dem.summary, "soil_bin").get("surface_height_mm")
    b = _section(sph.scene, "bin").get("height_mm")
    if _differs(a, b, rel=SOIL_HEIGHT_TOLERANCE):
        out.append(f"the soil heights differ: DEM settled surface {a:.4g} mm, SPH block "
                   f"bin.height_mm = {b:g} mm")
    for key in ("length_mm", "width_mm"):
        a, b = _section(dem.scene, "bin").get(key), _section(sph.scene, "bin").get(key)
        if _differs(a, b, rel=SOIL_HEIGHT_TOLERANCE):
            out.append(f"the bins differ in bin.{key}: DEM {a:g} mm, SPH {b:g} mm")
    a, b = blade_name(dem), blade_name(sph)
    if a and b and a != b:
        out.append(f"the runs cut with different blades: DEM {a} (roller.blade), SPH {b} "
                   "(blade.type): the comparison is not of one blade")
    blades = _number(dem.summary.get("blades"))
    if blades is not None and blades > 1:
        out.append(f"the DEM roller has {blades:g} blades (layout "
                   f"{dem.summary.get('layout', '?')!r}), the SPH run one: the DEM loads "
                   "are the whole roller's (use layout = \"single\")")
    if dem_direction(dem) == "reverse":
        out.append("the DEM run turns in reverse (kinematics.direction = \"reverse\", "
                   "up-cut), the SPH run forward (sph-cut always turns the blade forward, "
                   "down-cut): the two cut differently")
    a = _number(_section(dem.scene, "placement").get("axis_start_x_mm"))
    b = _number(kin.get("axis_start_x_mm"))
    if a is not None and b is not None and abs(a - b) > POSE_TOLERANCE_MM:
        out.append(f"the runs start the axis at different x: DEM "
                   f"placement.axis_start_x_mm = {a:g} mm, SPH kinematics.axis_start_x_mm "
                   f"= {b:g} mm")
    a = _number(_section(dem.scene, "roller").get("first_tip_angle_deg"))
    b = _number(kin.get("tip_start_angle_deg"))
    if a is not None and b is not None and \
            abs((a - b + 180.0) % 360.0 - 180.0) > ANGLE_TOLERANCE_DEG:
        out.append(f"the runs start the blade tip at different angles: DEM "
                   f"roller.first_tip_angle_deg = {a:g} deg, SPH "
                   f"kinematics.tip_start_angle_deg = {b:g} deg")
    return out


# -- the figures of the table ---------------------------------------------------------------

def decay_time(time: np.ndarray, speed: np.ndarray, *, fraction: float = DECAY_FRACTION
               ) -> tuple[float, float, float]:
    """Peak of a speed history, its time, and when it decays.

    Returns
    -------
    (peak, peak_time, decay_time) : floats
        Largest speed [m/s], its time [s], and the first time after it at which the
        speed is at most ``fraction`` x peak [s] (NaN if it never is).

    Examples
    --------
    >>> import numpy as np
    >>> decay_time(np.arange(6.0), np.array([0.0, 1.0, 4.0, 2.0, 0.4, 0.1]))
    (4.0, 2.0, 4.0)
    """
    speed = np.asarray(speed, float)
    k = int(np.argmax(speed))
    peak = float(speed[k])
    after = np.flatnonzero(speed[k:] <= fraction * peak)
    decay = float(time[k + after[0]]) if len(after) and peak > 0 else math.nan
    return peak, float(time[k]), decay


def _extreme(values: np.ndarray) -> float:
    """The sample of largest magnitude, with its sign (0 for an empty series)."""
    values = np.asarray(values, float)
    return float(values[int(np.argmax(np.abs(values)))]) if len(values) else 0.0


def run_figures(base: np.ndarray, cols: dict[str, np.ndarray], *,
                contact_fraction: float = CONTACT_FRACTION,
                decay_fraction: float = DECAY_FRACTION) -> dict[str, float]:
    """The table's figures of one method from its series on the common time base.

    Returns
    -------
    dict
        ``mean_force_N`` (time mean of ``|F|`` over the samples in contact),
        ``mean_force_all_N`` (over the whole base), ``peak_force_N``; for the cutting
        resistance ``-F_x``, the lateral force ``F_y``, the vertical force ``F_z`` and the
        drive torque ``M``: ``mean_<name>`` (in contact) and ``peak_<name>`` (the sample
        of largest magnitude, signed); ``contact_start_s``, ``contact_end_s``,
        ``blade_work_J`` (at the end); the energies at the end where the method records
        them, NaN where it does not: ``drive_energy_end_J`` (DEM), ``plastic_work_end_J``,
        ``kinetic_energy_end_J``, ``kinetic_energy_peak_J`` and
        ``kinetic_energy_contact_peak_J`` (the peak from the first to the last sample in
        contact) (SPH); and per layer
        ``<layer>_peak_speed_m_per_s`` (peak of the layer mean speed),
        ``<layer>_peak_time_s``, ``<layer>_decay_s``.
    """
    mag = cols["force_magnitude_N"]
    peak = float(mag.max())
    contact = mag > contact_fraction * peak if peak > 0 else np.zeros(len(mag), bool)
    idx = np.flatnonzero(contact)

    def in_contact(values: np.ndarray) -> float:
        return float(values[contact].mean()) if contact.any() else 0.0

    out = {"mean_force_N": in_contact(mag), "mean_force_all_N": float(mag.mean()),
           "peak_force_N": peak}
    for name, column in (("cutting_resistance_N", "cutting_resistance_N"),
                         ("lateral_force_N", "force_y_N"),
                         ("vertical_force_N", "force_z_N"), ("torque_Nm", "torque_Nm")):
        out[f"mean_{name}"] = in_contact(cols[column])
        out[f"peak_{name}"] = _extreme(cols[column])
    out.update({"contact_start_s": float(base[idx[0]]) if len(idx) else math.nan,
                "contact_end_s": float(base[idx[-1]]) if len(idx) else math.nan,
                "blade_work_J": float(cols["blade_work_J"][-1])})
    for key, column in (("drive_energy_end_J", "drive_energy_J"),
                        ("plastic_work_end_J", "plastic_work_J"),
                        ("kinetic_energy_end_J", "kinetic_energy_J")):
        out[key] = float(cols[column][-1]) if column in cols else math.nan
    out["kinetic_energy_peak_J"] = (float(cols["kinetic_energy_J"].max())
                                    if "kinetic_energy_J" in cols else math.nan)
    # the peak while the blade is in the soil: soil thrown out of the SPH box falls
    # freely afterwards and makes the whole-run peak a measure of that, not of the cut
    out["kinetic_energy_contact_peak_J"] = (
        float(cols["kinetic_energy_J"][idx[0]:idx[-1] + 1].max())
        if "kinetic_energy_J" in cols and len(idx) else math.nan)
    for k in LAYERS:
        p, tp, td = decay_time(base, cols[f"{k}_mean_speed_m_per_s"], fraction=decay_fraction)
        out[f"{k}_peak_speed_m_per_s"], out[f"{k}_peak_time_s"], out[f"{k}_decay_s"] = p, tp, td
    return out


TABLE_ROWS = (
    ("mean_force_N", "mean blade force in contact |F|", "N"),
    ("mean_force_all_N", "mean blade force over the time base |F|", "N"),
    ("peak_force_N", "peak blade force |F|", "N"),
    ("mean_cutting_resistance_N", "mean cutting resistance in contact -F_x", "N"),
    ("peak_cutting_resistance_N", "peak cutting resistance -F_x (signed extreme)", "N"),
    ("mean_lateral_force_N", "mean lateral force in contact F_y", "N"),
    ("peak_lateral_force_N", "peak lateral force F_y (signed extreme)", "N"),
    ("mean_vertical_force_N", "mean vertical force in contact F_z", "N"),
    ("peak_vertical_force_N", "peak vertical force F_z (signed extreme)", "N"),
    ("mean_torque_Nm", "mean drive torque in contact", "N m"),
    ("peak_torque_Nm", "peak drive torque (signed extreme)", "N m"),
    ("contact_start_s", "first sample in contact", "s"),
    ("contact_end_s", "last sample in contact", "s"),
    ("blade_work_J", "blade work at the end", "J"),
    ("drive_energy_end_J", "drive energy (rotation) at the end (DEM only)", "J"),
    ("plastic_work_end_J", "plastic work at the end (SPH only)", "J"),
    ("kinetic_energy_end_J", "soil kinetic energy at the end (SPH only)", "J"),
    ("kinetic_energy_peak_J", "peak soil kinetic energy (SPH only)", "J"),
    ("kinetic_energy_contact_peak_J", "peak soil kinetic energy while in contact (SPH only)",
     "J"),
) + tuple(row for k in LAYERS for row in (
    (f"{k}_peak_speed_m_per_s", f"{k} layer: peak of the mean speed", "m/s"),
    (f"{k}_peak_time_s", f"{k} layer: time of the peak", "s"),
    (f"{k}_decay_s", f"{k} layer: decayed to {DECAY_FRACTION:g} x peak", "s")))
"""Rows of the comparison table: key, description, unit (NaN where a method does not
record the quantity: the DEM run records no soil kinetic energy or dissipation, the SPH
run no separate drive energy)."""


@dataclass(frozen=True)
class CutComparison:
    """DEM and SPH cuts on one time base (the Result of :func:`compare_runs`).

    Attributes
    ----------
    dem_dir, sph_dir : str
        The two output folders.
    time_base : dict
        ``start_s``, ``end_s``, ``interval_s`` [s] and ``samples`` [-].
    metrics : dict of str -> dict
        Per table row: ``{"DEM": value, "SPH": value, "ratio": DEM / SPH, "unit": ...,
        "description": ...}`` (ratio NaN where SPH is 0 or a value is NaN).
    runs : dict of str -> dict
        Per method: ``folder``; ``particles``, ``steps``, ``simulated_s``, ``wall_s`` from
        its summary; ``blade`` (:func:`blade_name`, ``""`` when not recorded) and
        ``blades`` (DEM: the summary's blade count; SPH: 1).
    figure_png, table_csv, table_md, timeseries_csv, summary_json : str
        Paths of the outputs ("" when not written).
    warnings : list of str
        What may make the comparison mislead (:func:`comparison_warnings`).
    """

    dem_dir: str
    sph_dir: str
    time_base: dict
    metrics: dict
    runs: dict
    figure_png: str = ""
    table_csv: str = ""
    table_md: str = ""
    timeseries_csv: str = ""
    summary_json: str = ""
    warnings: list = field(default_factory=list)
    series: dict = field(default_factory=dict, repr=False)

    def as_dict(self) -> dict:
        """JSON-ready dictionary (without the resampled series; NaN as None)."""
        return finite_json({f.name: getattr(self, f.name) for f in fields(self)
                            if f.name != "series"})


def _ratio(a: float, b: float) -> float:
    if not (math.isfinite(a) and math.isfinite(b)) or b == 0:
        return math.nan
    return a / b


OUTPUT_FILES = ("cut_comparison.png", "cut_comparison.csv", "cut_comparison.md",
                "cut_comparison_timeseries.csv", "cut_comparison.json")
"""The files :func:`compare_runs` writes in its output folder."""


def compare_runs(dem: CutRun, sph: CutRun, *, interval: float | None = None,
                 out_dir: str | Path | None = None, figure: bool = True) -> CutComparison:
    """Put a DEM and an SPH cut on one time base; tabulate and plot them.

    Parameters
    ----------
    dem, sph : CutRun
        From :func:`read_dem_run` and :func:`read_sph_run`.
    interval : float or None
        Spacing of the common time base [s] (None: the coarser sampling of the two).
    out_dir : path-like or None
        Folder for ``cut_comparison.png``, ``cut_comparison.csv`` (table),
        ``cut_comparison.md``, ``cut_comparison_timeseries.csv`` and
        ``cut_comparison.json`` (all atomic; :data:`OUTPUT_FILES`), checked writable first
        and cleared of an earlier comparison's files once the new one is computed (a
        refused comparison leaves them); None writes nothing.
    figure : bool
        Write the PNG (matplotlib, Agg).

    Returns
    -------
    CutComparison
    """
    if out_dir is not None:
        from soilbin.outdir import prepare_output_dir, remove_previous_outputs

        out = prepare_output_dir(out_dir, what="--out")
    base = common_time_base([dem, sph], interval=interval)
    series = {"DEM": resampled_columns(dem, base), "SPH": resampled_columns(sph, base)}
    figures = {m: run_figures(base, series[m]) for m in METHODS}
    metrics = {}
    for key, description, unit in TABLE_ROWS:
        a, b = figures["DEM"][key], figures["SPH"][key]
        metrics[key] = {"DEM": a, "SPH": b, "ratio": _ratio(a, b), "unit": unit,
                        "description": description}
    runs = {}
    for m, run in (("DEM", dem), ("SPH", sph)):
        s = run.summary
        runs[m] = {"folder": run.folder, "particles": s.get("particles"),
                   "steps": s.get("steps"), "simulated_s": s.get("simulated_s"),
                   "wall_s": s.get("wall_s"), "blade": blade_name(run),
                   "blades": s.get("blades") if m == "DEM" else 1}
    time_base = {"start_s": float(base[0]), "end_s": float(base[-1]),
                 "interval_s": float(base[1] - base[0]) if len(base) > 1 else 0.0,
                 "samples": int(len(base))}
    paths = {"figure_png": "", "table_csv": "", "table_md": "", "timeseries_csv": "",
             "summary_json": ""}
    result = CutComparison(dem_dir=dem.folder, sph_dir=sph.folder, time_base=time_base,
                           metrics=metrics, runs=runs, warnings=comparison_warnings(dem, sph),
                           series={"time_s": base, **series})
    if out_dir is None:
        return result
    from soilbin.atomic import write_text_atomic

    # only now that the new comparison exists: a refused one leaves the earlier files
    remove_previous_outputs(out, names=OUTPUT_FILES)

    paths["table_csv"] = str(write_text_atomic(out / "cut_comparison.csv",
                                               table_csv(result)))
    paths["table_md"] = str(write_text_atomic(out / "cut_comparison.md",
                                              table_markdown(result)))
    paths["timeseries_csv"] = str(write_text_atomic(out / "cut_comparison_timeseries.csv",
                                                    timeseries_csv(result)))
    if figure:
        paths["figure_png"] = str(plot_comparison(result, out / "cut_comparison.png"))
    paths["summary_json"] = str(out / "cut_comparison.json")
    result = replace(result, **paths)
    write_text_atomic(out / "cut_comparison.json",
                      json_text(result.as_dict(), indent=2, sort_keys=True) + "\n")
    return result


# -- writers ------------------------------------------------------------------------------

def _fmt(value: float) -> str:
    return "nan" if not math.isfinite(value) else f"{value:.6g}"


def table_csv(result: CutComparison) -> str:
    """The table as CSV: ``quantity,unit,DEM,SPH,ratio_DEM_SPH,description``."""
    lines = ["quantity,unit,DEM,SPH,ratio_DEM_SPH,description"]
    for key, row in result.metrics.items():
        lines.append(",".join([key, row["unit"], _fmt(row["DEM"]), _fmt(row["SPH"]),
                               _fmt(row["ratio"]), f'"{row["description"]}"']))
    return "\n".join(lines) + "\n"


def table_markdown(result: CutComparison) -> str:
    """The table as a Markdown table (3 significant digits, ratio to 2 decimals)."""
    def num(v: float) -> str:
        return "–" if not math.isfinite(v) else f"{v:.3g}"

    tb = result.time_base
    lines = [f"Time base {tb['start_s']:.3f}–{tb['end_s']:.3f} s every "
             f"{1e3 * tb['interval_s']:.3g} ms ({tb['samples']} samples).", "",
             "| quantity | unit | DEM | SPH | DEM/SPH |", "|---|---|---|---|---|"]
    for row in result.metrics.values():
        ratio = "–" if not math.isfinite(row["ratio"]) else f"{row['ratio']:.2f}"
        description = row["description"].replace("|", "\\|")  # |F| inside a cell
        lines.append(f"| {description} | {row['unit']} | {num(row['DEM'])} | "
                     f"{num(row['SPH'])} | {ratio} |")
    return "\n".join(lines) + "\n"


def timeseries_csv(result: CutComparison) -> str:
    """The resampled series: ``time_s`` then ``DEM_<column>`` and ``SPH_<column>``."""
    names = ["time_s"]
    data = [result.series["time_s"]]
    for m in METHODS:
        for name, values in result.series[m].items():
            names.append(f"{m}_{name}")
            data.append(values)
    rows = np.column_stack(data)
    return "\n".join([",".join(names)] + [",".join(f"{v:.9g}" for v in r) for r in rows]) + "\n"


def figure_title(result: CutComparison) -> str:
    """The figure's title, from the runs' blades (``result.runs``): "Single IT245 blade,
    DEM (solid) and SPH (dashed)" when both cut the same blade and the DEM roller has one
    blade; "DEM IT245 blade (solid), SPH IT225 blade (dashed)" when they differ; a
    blade a folder does not record is left out."""
    dem, sph = result.runs.get("DEM", {}), result.runs.get("SPH", {})
    a, b = dem.get("blade") or "", sph.get("blade") or ""
    if a and a == b:
        blades = dem.get("blades")
        if blades == 1:
            return f"Single {a} blade, DEM (solid) and SPH (dashed)"
        if isinstance(blades, int) and blades > 1:
            return f"{a} blade: DEM roller of {blades} (solid), SPH one blade (dashed)"
        return f"{a} blade, DEM (solid) and SPH (dashed)"
    if not a and not b:
        return "DEM (solid) and SPH (dashed)"
    return (f"DEM{f' {a} blade' if a else ''} (solid), "
            f"SPH{f' {b} blade' if b else ''} (dashed)")


def plot_comparison(result: CutComparison, path: str | Path) -> Path:
    """The figure: blade force, drive torque, work and energy, layer mean speeds.

    Four panels on the common time base: (a) ``|F|``, the cutting resistance ``-F_x`` and
    the vertical force ``F_z``; (b) the drive torque; (c) the cumulative blade work of
    both methods, the DEM drive energy, the SPH plastic work and soil kinetic energy;
    (d) the mean speed of the top, middle and deep layers. DEM solid, SPH dashed; the
    title names the blade(s) (:func:`figure_title`). Written atomically (matplotlib, Agg).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from soilbin.atomic import write_atomic

    t = result.series["time_s"]
    dem, sph = result.series["DEM"], result.series["SPH"]
    fig, axes = plt.subplots(4, 1, figsize=(7.0, 10.0), sharex=True)
    ax = axes[0]
    for column, colour, label in (("force_magnitude_N", "C0", "|F|"),
                                  ("cutting_resistance_N", "C3", "$-F_x$"),
                                  ("force_z_N", "C2", "$F_z$")):
        ax.plot(t, dem[column], f"{colour}-", lw=0.9, label=f"DEM {label}")
        ax.plot(t, sph[column], f"{colour}--", lw=0.9, label=f"SPH {label}")
    ax.axhline(0.0, color="0.6", lw=0.5)
    ax.set_ylabel("force on the blade [N]")
    ax.legend(fontsize=7, ncol=3)
    ax = axes[1]
    ax.plot(t, dem["torque_Nm"], "C0-", lw=0.9, label="DEM")
    ax.plot(t, sph["torque_Nm"], "C0--", lw=0.9, label="SPH")
    ax.axhline(0.0, color="0.6", lw=0.5)
    ax.set_ylabel("drive torque [N m]")
    ax.legend(fontsize=7)
    ax = axes[2]
    ax.plot(t, dem["blade_work_J"], "C0-", label="DEM blade work")
    ax.plot(t, sph["blade_work_J"], "C0--", label="SPH blade work")
    ax.plot(t, dem["drive_energy_J"], "C2-", lw=0.9, label="DEM drive energy (rotation)")
    ax.plot(t, sph["plastic_work_J"], "C1--", label="SPH plastic work")
    ax.plot(t, sph["kinetic_energy_J"], "C4--", lw=0.9, label="SPH soil kinetic energy")
    ax.set_ylabel("energy [J]")
    ax.legend(fontsize=7)
    ax = axes[3]
    for k, colour in zip(LAYERS, ("C3", "C1", "C0"), strict=True):
        ax.plot(t, dem[f"{k}_mean_speed_m_per_s"], f"{colour}-", label=f"DEM {k}")
        ax.plot(t, sph[f"{k}_mean_speed_m_per_s"], f"{colour}--", label=f"SPH {k}")
    ax.set_ylabel("layer mean speed [m/s]")
    ax.set_xlabel("time [s]")
    ax.legend(fontsize=7, ncol=2)
    axes[0].set_title(figure_title(result), fontsize=10)
    fig.tight_layout()
    try:
        return write_atomic(path, lambda p: fig.savefig(p, dpi=100, format="png"))
    finally:
        plt.close(fig)


def compare_cut_folders(dem_dir: str | Path, sph_dir: str | Path, *,
                        out_dir: str | Path | None, interval: float | None = None,
                        figure: bool = True) -> CutComparison:
    """Read a ``soilbin till`` and a ``soilbin sph-cut`` folder and compare them."""
    return compare_runs(read_dem_run(dem_dir), read_sph_run(sph_dir), interval=interval,
                        out_dir=out_dir, figure=figure)
