"""Materials and contact-pair parameters, validated with their units.

A :class:`Material` describes a solid (soil particle, 65Mn steel, a wall); a
:class:`ContactPair` the interaction of two materials. Both refuse nonsense before any
simulation starts, with the field, the value and the allowed range: the reference study's
Table 1 gives 65Mn a Poisson's ratio of "210" (that is E in GPa), refused as a Poisson's
ratio (0 <= nu < 0.5); and values in the wrong unit are refused with the unit meant:

- a Young's or shear modulus below :data:`MIN_MODULUS` (1e4 Pa; the softest DEM soil
  used is 5e6 Pa), as ``youngs_modulus = 210`` or ``shear_modulus = 79.0`` (GPa meant);
- a density outside :data:`MIN_DENSITY` to :data:`MAX_DENSITY` (100 to 30,000 kg/m^3),
  as ``density = 7.85`` (g/cm^3 meant).

No upper bound on the moduli: a rigid wall is modelled by a huge E (1e30 Pa).
"""

from __future__ import annotations

from typing import Literal, Self

from pydantic import field_validator, model_validator

from soilbin.config import ConfigModel, field

RollingModelName = Literal["none", "constant_torque", "epsd", "liggghts_cdt"]
"""Rolling resistance laws by name: none, type A, type C, LIGGGHTS' cdt
(``soilbin.dem.contact.rolling``); here so that configs can name them without Numba."""

MIN_MODULUS = 1.0e4
"""Least Young's or shear modulus of a :class:`Material` [Pa]: below it a value in GPa or
MPa typed as Pa (soft DEM soils are ~1e6-1e8 Pa, steel 2.1e11 Pa)."""
MIN_DENSITY = 100.0
"""Least solid density of a :class:`Material` [kg/m^3]: below it a value in g/cm^3."""
MAX_DENSITY = 30000.0
"""Largest solid density of a :class:`Material` [kg/m^3] (osmium: 22,590)."""


def _pa(value: float) -> str:
    """``7.9e10`` and ``1e4``, not ``7.9e+10`` and ``1e+04``."""
    mantissa, _, exponent = f"{value:.3g}".partition("e")
    return f"{mantissa}e{int(exponent)}" if exponent else mantissa


def _positive_number(value) -> bool:
    """A number above 0 (not a switch): one a unit hint can be given for."""
    return isinstance(value, int | float) and not isinstance(value, bool) and value > 0


def _modulus_hint(value: float) -> str:
    """What a modulus below MIN_MODULUS probably meant (the message of a refusal)."""
    return (f"below {_pa(MIN_MODULUS)} Pa, the least allowed: did you mean {value:g} GPa = "
            f"{_pa(value * 1e9)} Pa, or {value:g} MPa = {_pa(value * 1e6)} Pa?")


class Material(ConfigModel):
    """An isotropic elastic solid.

    Give ``youngs_modulus`` or ``shear_modulus`` (not both); the other follows from
    ``poisson_ratio`` via E = 2 G (1 + nu).
    """

    name: str = field(..., description="material name, used to refer to it")
    density: float = field(..., unit="kg/m^3", ge=MIN_DENSITY, le=MAX_DENSITY,
                           description="solid (particle) density, 100 to 30,000")
    poisson_ratio: float = field(..., unit="-", ge=0.0, lt=0.5, description="Poisson's ratio")
    youngs_modulus: float | None = field(None, unit="Pa", ge=MIN_MODULUS,
                                         description="Young's modulus, at least 1e4")
    shear_modulus: float | None = field(None, unit="Pa", ge=MIN_MODULUS,
                                        description="shear modulus, at least 1e4")
    yield_strength: float | None = field(
        None, unit="Pa", gt=0.0,
        description="yield strength Y for the hysteretic spring model (K1 = 5 R* min(Y1, Y2)); "
        "optional here, required by that model (the lab-test configs check it at load)")

    # "before" validators: they name the unit meant ahead of the plain range check (ge),
    # which the key tables show; zero and negative values get that plain check
    @field_validator("density", mode="before")
    @classmethod
    def _density_in_kg_per_m3(cls, value):
        if _positive_number(value) and value < MIN_DENSITY:
            raise ValueError(f"below {MIN_DENSITY:g} kg/m^3, the least allowed: did you mean "
                             f"{value:g} g/cm^3 = {value * 1000:g} kg/m^3?")
        return value

    @field_validator("youngs_modulus", "shear_modulus", mode="before")
    @classmethod
    def _modulus_in_pa(cls, value):
        if _positive_number(value) and value < MIN_MODULUS:
            raise ValueError(_modulus_hint(value))
        return value

    @model_validator(mode="after")
    def _one_modulus(self) -> Self:
        if (self.youngs_modulus is None) == (self.shear_modulus is None):
            raise ValueError(f"material '{self.name}': give exactly one of youngs_modulus [Pa] "
                             "or shear_modulus [Pa]")
        return self

    @property
    def youngs(self) -> float:
        """Young's modulus E [Pa]."""
        if self.youngs_modulus is not None:
            return self.youngs_modulus
        return 2.0 * self.shear_modulus * (1.0 + self.poisson_ratio)

    @property
    def shear(self) -> float:
        """Shear modulus G [Pa]."""
        if self.shear_modulus is not None:
            return self.shear_modulus
        return self.youngs_modulus / (2.0 * (1.0 + self.poisson_ratio))


class ContactPair(ConfigModel):
    """Interaction parameters of two materials."""

    restitution: float = field(..., unit="-", gt=0.0, le=1.0,
                               description="coefficient of restitution e")
    static_friction: float = field(..., unit="-", ge=0.0, le=10.0,
                                   description="sliding (Coulomb) friction coefficient mu")
    rolling_friction: float = field(0.0, unit="-", ge=0.0, le=1.0,
                                    description="rolling friction coefficient mu_r")
    rolling_damping_ratio: float = field(0.3, unit="-", ge=0.0, le=1.0,
                                         description="rolling damping ratio eta_r (type C)")
    normal_damping_ratio: float = field(
        0.0, unit="-", ge=0.0, le=1.0,
        description="viscous damping ratio added to the hysteretic spring model (0: pure "
        "Walton & Braun; a small value such as 0.05 damps elastic ringing in beds at rest)")


def effective_youngs_modulus(a: Material, b: Material) -> float:
    """E* = 1 / ((1 - nu_a^2)/E_a + (1 - nu_b^2)/E_b) [Pa]."""
    return 1.0 / ((1.0 - a.poisson_ratio**2) / a.youngs + (1.0 - b.poisson_ratio**2) / b.youngs)


def effective_shear_modulus(a: Material, b: Material) -> float:
    """G* = 1 / (2 (2 - nu_a)(1 + nu_a)/E_a + 2 (2 - nu_b)(1 + nu_b)/E_b) [Pa]."""
    return 1.0 / (2.0 * (2.0 - a.poisson_ratio) * (1.0 + a.poisson_ratio) / a.youngs
                  + 2.0 * (2.0 - b.poisson_ratio) * (1.0 + b.poisson_ratio) / b.youngs)
