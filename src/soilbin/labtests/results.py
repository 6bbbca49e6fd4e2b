"""Results of the virtual lab tests, and their JSON form for ``soilbin labtest ... --json``.

:class:`ReposeResult` and :class:`SlipResult` are frozen; angles inside are radians, and
:meth:`as_json` gives degrees and millimetres under keys with the unit in the name
(``angle_deg``, ``heap_height_mm``). NaN (a quantity not measured) becomes ``null``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


def _number(value: float | None) -> float | None:
    if value is None:
        return None
    value = float(value)
    return value if math.isfinite(value) else None


def _deg(value: float | None) -> float | None:
    number = _number(value)
    return None if number is None else math.degrees(number)


def _mm(value: float | None) -> float | None:
    number = _number(value)
    return None if number is None else number * 1e3


@dataclass(frozen=True)
class ReposeResult:
    """Result of one angle-of-repose test.

    Attributes
    ----------
    setup : str
        ``"funnel"`` or ``"lifting_cylinder"``.
    angle : float
        Particle-based angle of repose, mean over sectors [rad].
    spread : float
        Standard deviation of the sector angles [rad]; NaN (``spread_deg`` null) when
        fewer than two sectors were fitted.
    sector_angles : tuple of float
        Angle of each sector [rad] (NaN where not fitted).
    angle_image : float
        Image-based angle, mean of both flanks of the rendered side view [rad]; NaN when
        the image was excluded.
    angle_image_left, angle_image_right : float
        The two flanks of the side view [rad].
    image_status : str
        ``"ok"`` or ``"excluded: <reason>"``.
    heap_height : float
        Heap height above the base [m].
    base_radius : float
        Base radius of the heap [m].
    particle_count : int
        Number of particles (clumps) [-]; funnel: those that left the funnel (all of
        them once it emptied; a blocked funnel's held particles are left out).
    simulated_time : float
        Simulated time of the whole run [s].
    settle_time : float
        Simulated time at which the heap counted as settled [s]; NaN if it never did.
    settled : bool
        Whether the settle criteria were met before the maximum time.
    wall_time : float
        Wall-clock time of the run [s].
    message : str
        Empty, or what the run reports (why it did not settle, a clogged funnel).
    """

    setup: str
    angle: float
    spread: float
    sector_angles: tuple[float, ...]
    angle_image: float
    angle_image_left: float
    angle_image_right: float
    image_status: str
    heap_height: float
    base_radius: float
    particle_count: int
    simulated_time: float
    settle_time: float
    settled: bool
    wall_time: float
    message: str = ""

    @property
    def angle_deg(self) -> float:
        """Particle-based angle of repose [deg]."""
        return math.degrees(self.angle)

    @property
    def angle_image_deg(self) -> float:
        """Image-based angle of repose [deg]."""
        return math.degrees(self.angle_image)

    @classmethod
    def from_measurements(cls, *, setup: str, profile, image, particle_count: int,
                          simulated_time: float, settle_time: float, settled: bool,
                          wall_time: float) -> ReposeResult:
        """Build a result from the two measurements of a settled heap.

        Parameters
        ----------
        setup : str
            ``"funnel"`` or ``"lifting_cylinder"``.
        profile : soilbin.labtests.heap_profile.HeapProfileResult
            The particle-based measurement.
        image : soilbin.labtests.heap_render.RenderedHeapAngle
            The image-based measurement.
        particle_count : int
            Number of particles (clumps) [-] (the profile counts spheres).
        simulated_time, settle_time, wall_time : float
            [s]
        settled : bool
            Whether the heap settled.
        """
        status = "ok" if image.ok else f"excluded: {image.reason}"
        return cls(setup=setup, angle=profile.angle, spread=profile.spread,
                   sector_angles=tuple(float(a) for a in profile.sector_angles),
                   angle_image=image.mean, angle_image_left=image.left,
                   angle_image_right=image.right, image_status=status,
                   heap_height=profile.height, base_radius=profile.base_radius,
                   particle_count=int(particle_count), simulated_time=float(simulated_time),
                   settle_time=float(settle_time), settled=bool(settled),
                   wall_time=float(wall_time))

    def as_json(self) -> dict:
        """JSON-ready record.

        Keys: ``test`` (``"repose"``), ``setup``, ``angle_deg``, ``angle_image_deg``,
        ``angle_image_left_deg``, ``angle_image_right_deg``, ``image_status``,
        ``spread_deg``, ``sector_angles_deg``, ``heap_height_mm``, ``base_radius_mm``,
        ``particle_count``, ``simulated_time_s``, ``settle_time_s``, ``settled``,
        ``wall_time_s``, ``message``.
        """
        return {
            "test": "repose",
            "setup": self.setup,
            "angle_deg": _deg(self.angle),
            "angle_image_deg": _deg(self.angle_image),
            "angle_image_left_deg": _deg(self.angle_image_left),
            "angle_image_right_deg": _deg(self.angle_image_right),
            "image_status": self.image_status,
            "spread_deg": _deg(self.spread),
            "sector_angles_deg": [_deg(a) for a in self.sector_angles],
            "heap_height_mm": _mm(self.heap_height),
            "base_radius_mm": _mm(self.base_radius),
            "particle_count": int(self.particle_count),
            "simulated_time_s": _number(self.simulated_time),
            "settle_time_s": _number(self.settle_time),
            "settled": bool(self.settled),
            "wall_time_s": _number(self.wall_time),
            "message": self.message,
        }


@dataclass(frozen=True)
class SlipResult:
    """Result of one tilting-plate slip test.

    Attributes
    ----------
    angle : float
        Sliding friction angle [rad]; NaN when the fraction was never reached.
    plate_angles : tuple of float
        Plate angle of each recorded frame [rad].
    fractions : tuple of float
        Fraction of the particles slid by each frame [-].
    slide_fraction : float
        The set fraction that defines the angle [-].
    slide_threshold : float
        In-plane displacement relative to the plate beyond which a particle has slid [m].
    particle_count : int
        Number of particles (clumps) [-].
    simulated_time, settle_time, wall_time : float
        Simulated time of the run, of the settling before the tilt, and wall-clock time
        [s].
    """

    angle: float
    plate_angles: tuple[float, ...]
    fractions: tuple[float, ...]
    slide_fraction: float
    slide_threshold: float
    particle_count: int
    simulated_time: float
    settle_time: float
    wall_time: float

    @property
    def angle_deg(self) -> float:
        """Sliding friction angle [deg]."""
        return math.degrees(self.angle)

    @property
    def reached(self) -> bool:
        """Whether the slide fraction was exceeded (the angle is measured)."""
        return math.isfinite(self.angle)

    @classmethod
    def from_measurement(cls, *, measurement, particle_count: int, simulated_time: float,
                         settle_time: float, wall_time: float) -> SlipResult:
        """Build a result from a :class:`~soilbin.labtests.slip_measure.SlipMeasurement`."""
        return cls(angle=measurement.angle,
                   plate_angles=tuple(float(a) for a in measurement.plate_angles),
                   fractions=tuple(float(f) for f in measurement.fractions),
                   slide_fraction=measurement.slide_fraction,
                   slide_threshold=measurement.slide_threshold,
                   particle_count=int(particle_count), simulated_time=float(simulated_time),
                   settle_time=float(settle_time), wall_time=float(wall_time))

    def as_json(self) -> dict:
        """JSON-ready record.

        Keys: ``test`` (``"slip"``), ``angle_deg`` (the slip angle; null when not
        reached), ``reached``, ``tan_slip_angle`` (tan of the slip angle: not the static
        friction coefficient, the particles roll as well as slide),
        ``friction_coefficient`` (deprecated: the same value as ``tan_slip_angle``, kept
        for readers of older records), ``slide_fraction``,
        ``slide_threshold_mm``, ``fraction_curve`` (``{"plate_angle_deg": [...],
        "fraction": [...]}``), ``max_fraction``, ``particle_count``, ``simulated_time_s``,
        ``settle_time_s``, ``wall_time_s``.
        """
        angle = _number(self.angle)
        return {
            "test": "slip",
            "angle_deg": _deg(self.angle),
            "reached": self.reached,
            "tan_slip_angle": None if angle is None else math.tan(angle),
            # deprecated, the same value: kept so that older readers keep working
            "friction_coefficient": None if angle is None else math.tan(angle),
            "slide_fraction": float(self.slide_fraction),
            "slide_threshold_mm": _mm(self.slide_threshold),
            "fraction_curve": {
                "plate_angle_deg": [math.degrees(a) for a in self.plate_angles],
                "fraction": [float(f) for f in self.fractions],
            },
            "max_fraction": max(self.fractions) if self.fractions else None,
            "particle_count": int(self.particle_count),
            "simulated_time_s": _number(self.simulated_time),
            "settle_time_s": _number(self.settle_time),
            "wall_time_s": _number(self.wall_time),
        }
