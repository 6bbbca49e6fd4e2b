"""SphModel: the immutable parameters and topology of an SPH soil simulation.

A builder (:mod:`soilbin.sph.boundaries`, :mod:`soilbin.sph.scene`) produces an
:class:`SphModel`; the changing arrays live in :class:`soilbin.sph.state.SphState`.
Everything here is SI, angles in radians.

Drucker-Prager matching (Bui et al. 2008, eqs. 23-24; e.g. Chen & Mizuno 1990):

* ``plane_strain``: ``alpha_phi = tan phi / sqrt(9 + 12 tan^2 phi)``,
  ``k_c = 3 c / sqrt(9 + 12 tan^2 phi)``
* ``compression``: ``alpha_phi = 2 sin phi / (sqrt 3 (3 - sin phi))``,
  ``k_c = 6 c cos phi / (sqrt 3 (3 - sin phi))`` (outer cone)
* ``extension``: the same with ``3 + sin phi`` (inner cone)

and alpha_psi is the same expression with the dilatancy angle psi in place of phi.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from soilbin.errors import InputError
from soilbin.sph.constitutive import LODE_MOHR_COULOMB, MODEL_DRUCKER_PRAGER, MODEL_MAT147
from soilbin.sph.kernels import KERNEL_CUBIC_SPLINE, KERNEL_WENDLAND_C2

KIND_SOIL = 0
KIND_WALL = 1
KIND_LOST = 2
"""A soil particle that left the bin (outside :attr:`SphModel.bin_lo` ..
:attr:`SphModel.bin_hi`): the solver freezes it and leaves it out of every neighbour
row."""
DP_MATCHES = ("plane_strain", "compression", "extension")


def drucker_prager_constants(*, friction_angle: float, cohesion: float,
                             match: str) -> tuple[float, float]:
    """Drucker-Prager ``(alpha_phi [-], k_c [Pa])`` matched to Mohr-Coulomb.

    Parameters
    ----------
    friction_angle : float
        phi [rad].
    cohesion : float
        c [Pa].
    match : {"plane_strain", "compression", "extension"}
        Which Mohr-Coulomb fit (module docstring).
    """
    if match == "plane_strain":
        t = math.tan(friction_angle)
        root = math.sqrt(9.0 + 12.0 * t * t)
        return t / root, 3.0 * cohesion / root
    s = math.sin(friction_angle)
    if match == "compression":
        den = math.sqrt(3.0) * (3.0 - s)
    elif match == "extension":
        den = math.sqrt(3.0) * (3.0 + s)
    else:
        raise InputError(f"soil.dp_match = {match!r}: must be one of {', '.join(DP_MATCHES)}")
    return 2.0 * s / den, 6.0 * cohesion * math.cos(friction_angle) / den


@dataclass(frozen=True)
class SoilParameters:
    """Elasto-plastic soil constants in SI units.

    Attributes
    ----------
    density : float
        Reference density rho_0 [kg/m^3].
    youngs_modulus : float
        E [Pa].
    poisson_ratio : float
        nu [-].
    friction_angle : float
        phi [rad].
    cohesion : float
        c [Pa].
    dilatancy_angle : float
        psi [rad] (psi = 0: no plastic volume change; psi = phi: associated flow).
    ahyp : float
        MAT 147 apex-rounding parameter [Pa]; 0 gives the sharp Mohr-Coulomb apex.
    tension_cutoff : float
        Largest allowed mean stress sigma_t [Pa] (>= 0).
    yield_model : int
        0 Drucker-Prager, 1 MAT 147 hyperbolic Mohr-Coulomb.
    lode_id : int
        MAT 147 Lode function: 0 Mohr-Coulomb, 1 Willam-Warnke.
    dp_match : str
        Drucker-Prager fit to Mohr-Coulomb.
    """

    density: float
    youngs_modulus: float
    poisson_ratio: float
    friction_angle: float
    cohesion: float = 0.0
    dilatancy_angle: float = 0.0
    ahyp: float = 0.0
    tension_cutoff: float = 0.0
    yield_model: int = MODEL_DRUCKER_PRAGER
    lode_id: int = LODE_MOHR_COULOMB
    dp_match: str = "plane_strain"

    def __post_init__(self) -> None:
        # named as a scene's [soil] keys (angles in degrees, the yield model by name)
        phi_deg, psi_deg = math.degrees(self.friction_angle), math.degrees(self.dilatancy_angle)
        checks = (("density", self.density, "kg/m^3", self.density > 0),
                  ("youngs_modulus", self.youngs_modulus, "Pa", self.youngs_modulus > 0),
                  ("poisson_ratio", self.poisson_ratio, "-", 0 <= self.poisson_ratio < 0.5),
                  ("friction_angle_deg", phi_deg, "deg",
                   0 <= self.friction_angle < math.pi / 2),
                  ("cohesion", self.cohesion, "Pa", self.cohesion >= 0),
                  ("dilatancy_angle_deg", psi_deg, "deg",
                   0 <= self.dilatancy_angle <= self.friction_angle),
                  ("ahyp", self.ahyp, "Pa", self.ahyp >= 0),
                  ("tension_cutoff", self.tension_cutoff, "Pa", self.tension_cutoff >= 0),
                  ("yield_model", self.yield_model, "-",
                   self.yield_model in (MODEL_DRUCKER_PRAGER, MODEL_MAT147)))
        allowed = {"poisson_ratio": "0 <= nu < 0.5", "friction_angle_deg": "0 <= phi < 90 deg",
                   "dilatancy_angle_deg": f"0 <= psi <= soil.friction_angle_deg = "
                   f"{phi_deg:g} deg",
                   "yield_model": f"{MODEL_DRUCKER_PRAGER} (\"drucker_prager\") or "
                   f"{MODEL_MAT147} (\"mat147\")"}
        for name, value, unit, ok in checks:
            if not ok:
                rule = allowed.get(name, "must be > 0" if name in ("density", "youngs_modulus")
                                   else "must be >= 0")
                rule = rule if rule.startswith("must") else f"allowed: {rule}"
                raise InputError(f"soil.{name} = {value:g} {unit}: {rule}")
        if self.yield_model == MODEL_MAT147:
            if self.friction_angle <= 0:
                raise InputError("soil.friction_angle_deg = 0 deg: the MAT 147 surface "
                                 "(soil.yield_model = \"mat147\") needs phi > 0; use "
                                 "soil.yield_model = \"drucker_prager\" for phi = 0")
            apex = self.cohesion / math.tan(self.friction_angle)
            if self.ahyp > 0 and apex == 0:  # no positive ahyp is below the bound
                raise InputError(
                    f"soil.ahyp = {self.ahyp:g} Pa: set soil.ahyp = 0 for a cohesionless "
                    "soil (soil.cohesion = 0 Pa), else the MAT 147 surface excludes the "
                    "stress-free state")
            if self.ahyp > 0 and self.ahyp >= apex:
                raise InputError(
                    f"soil.ahyp = {self.ahyp:g} Pa: must be 0 or smaller than soil.cohesion "
                    f"/ tan(soil.friction_angle_deg) = {self.cohesion:g} Pa / tan("
                    f"{phi_deg:g} deg) = {apex:g} Pa, else the MAT 147 surface excludes the "
                    "stress-free state")
        drucker_prager_constants(friction_angle=self.friction_angle, cohesion=self.cohesion,
                                 match=self.dp_match)

    @property
    def bulk_modulus(self) -> float:
        """K_b = E / (3 (1 - 2 nu)) [Pa]."""
        return self.youngs_modulus / (3.0 * (1.0 - 2.0 * self.poisson_ratio))

    @property
    def shear_modulus(self) -> float:
        """G = E / (2 (1 + nu)) [Pa]."""
        return self.youngs_modulus / (2.0 * (1.0 + self.poisson_ratio))

    @property
    def wave_speed(self) -> float:
        """Elastic P-wave speed ``sqrt((K_b + 4 G / 3) / rho_0)`` [m/s]."""
        return math.sqrt((self.bulk_modulus + 4.0 * self.shear_modulus / 3.0) / self.density)

    @property
    def k0_elastic(self) -> float:
        """Lateral earth-pressure coefficient of uniaxial elastic strain nu/(1-nu) [-]."""
        return self.poisson_ratio / (1.0 - self.poisson_ratio)

    def dp_constants(self) -> tuple[float, float, float]:
        """Drucker-Prager ``(alpha_phi, k_c [Pa], alpha_psi)``."""
        a, k = drucker_prager_constants(friction_angle=self.friction_angle,
                                        cohesion=self.cohesion, match=self.dp_match)
        a_psi, _ = drucker_prager_constants(friction_angle=self.dilatancy_angle,
                                            cohesion=0.0, match=self.dp_match)
        return a, k, a_psi


@dataclass(frozen=True)
class NumericalParameters:
    """Discretisation and stabilisation settings.

    Attributes
    ----------
    kernel_id : int
        0 cubic spline, 1 Wendland C2.
    smoothing_ratio : float
        h / dx [-] (1.2 in Bui et al. 2008).
    cfl : float
        Courant number of ``dt = cfl h / (c + |v|_max)`` [-].
    viscosity_alpha, viscosity_beta : float
        Monaghan artificial viscosity coefficients [-].
    artificial_stress : float
        Artificial-stress coefficient epsilon [-]; 0 disables it.
    artificial_stress_exponent : float
        Exponent n of ``f = (W(r)/W(dx))^n`` [-].
    damping : float
        Background velocity damping ``a = -damping v`` for quasi-static settling [1/s].

    Raises
    ------
    InputError
        A value out of range or not finite (``smoothing_ratio``, ``cfl`` and the
        exponent > 0; the others >= 0), or an unknown ``kernel_id``.
    """

    kernel_id: int = KERNEL_CUBIC_SPLINE
    smoothing_ratio: float = 1.2
    cfl: float = 0.2
    viscosity_alpha: float = 0.1
    viscosity_beta: float = 0.0
    artificial_stress: float = 0.5
    artificial_stress_exponent: float = 4.0
    damping: float = 0.0

    def __post_init__(self) -> None:
        # named as a scene's [numerics] keys; "not ok" refuses NaN too
        checks = (("smoothing_ratio", self.smoothing_ratio, self.smoothing_ratio > 0, "> 0"),
                  ("cfl", self.cfl, self.cfl > 0, "> 0"),
                  ("viscosity_alpha", self.viscosity_alpha, self.viscosity_alpha >= 0, ">= 0"),
                  ("viscosity_beta", self.viscosity_beta, self.viscosity_beta >= 0, ">= 0"),
                  ("artificial_stress", self.artificial_stress, self.artificial_stress >= 0,
                   ">= 0"),
                  ("artificial_stress_exponent", self.artificial_stress_exponent,
                   self.artificial_stress_exponent > 0, "> 0"),
                  ("damping", self.damping, self.damping >= 0, ">= 0 (1/s)"))
        for name, value, ok, rule in checks:
            if not ok or not math.isfinite(value):
                raise InputError(f"numerics.{name} = {value:g}: must be finite and {rule}")
        if self.kernel_id not in (KERNEL_CUBIC_SPLINE, KERNEL_WENDLAND_C2):
            raise InputError(f"numerics.kernel_id = {self.kernel_id!r}: must be "
                             f"{KERNEL_CUBIC_SPLINE} (cubic spline) or {KERNEL_WENDLAND_C2} "
                             "(Wendland C2)")


@dataclass(frozen=True)
class SphModel:
    """Parameters and topology: what does not change during a run.

    Attributes
    ----------
    dim : int
        2 (plane strain in the x-z plane, all y = 0) or 3.
    spacing : float
        Initial particle spacing dx [m].
    soil : SoilParameters
        Constitutive constants.
    numerics : NumericalParameters
        Discretisation settings.
    mass : ndarray of shape (n,)
        Particle masses [kg] (per metre of thickness in 2D [kg/m]).
    kind : ndarray of shape (n,), int8
        0 soil, 1 wall (fixed dummy particle).
    gravity : ndarray of shape (3,)
        Gravitational acceleration [m/s^2].
    periodic_length : float
        Period along x [m]; 0 for none.
    periodic_origin : float
        Lower x bound of the periodic cell [m].
    bin_lo, bin_hi : ndarray of shape (3,)
        Corners of the box [m] that soil stays in while it can still land in the bin: a
        soil particle outside it (thrown over a wall or off an open end, it would fall
        for ever) has left the bin, and the solver makes it :data:`KIND_LOST`. Default:
        no bound.
    wall_k0 : float or None
        Lateral stress ratio K0 with which the walls extrapolate the geostatic gradient
        (:func:`soilbin.sph.kernels_cpu.wall_stress_extrapolate`) [-]: that of the initial
        state (``build_soil_box(k0=...)``); None: the elastic ``nu / (1 - nu)``.
    """

    dim: int
    spacing: float
    soil: SoilParameters
    numerics: NumericalParameters
    mass: np.ndarray
    kind: np.ndarray
    gravity: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, -9.81]))
    periodic_length: float = 0.0
    periodic_origin: float = 0.0
    bin_lo: np.ndarray = field(default_factory=lambda: np.full(3, -np.inf))
    bin_hi: np.ndarray = field(default_factory=lambda: np.full(3, np.inf))
    wall_k0: float | None = None

    @property
    def wall_lateral_ratio(self) -> float:
        """K0 of the walls' stress extrapolation: :attr:`wall_k0`, or ``nu / (1 - nu)``."""
        return self.soil.k0_elastic if self.wall_k0 is None else float(self.wall_k0)

    @property
    def smoothing_length(self) -> float:
        """h = smoothing_ratio * dx [m]."""
        return self.numerics.smoothing_ratio * self.spacing

    @property
    def particle_count(self) -> int:
        """Number of particles, soil and wall."""
        return int(self.mass.shape[0])

    @property
    def soil_count(self) -> int:
        """Number of soil particles."""
        return int(np.count_nonzero(self.kind == KIND_SOIL))

    def time_step_limit(self, *, speed_max: float) -> float:
        """CFL limit ``cfl h / (c + |v|_max)`` [s].

        Parameters
        ----------
        speed_max : float
            Largest particle speed [m/s].
        """
        return self.numerics.cfl * self.smoothing_length / (self.soil.wave_speed + speed_max)
