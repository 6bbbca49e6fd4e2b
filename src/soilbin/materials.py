"""Materials and contact-pair parameters, validated with their units.

A :class:`Material` describes a solid (soil particle, 65Mn steel, a wall); a
:class:`ContactPair` the interaction of two materials. Both refuse nonsense before any
simulation starts: the reference study's Table 1 gives 65Mn a Poisson's ratio of "210"
(that is E in GPa), and such a value is rejected with the field, the value and the
allowed range.
"""

from __future__ import annotations

from typing import Literal, Self

from pydantic import model_validator

from soilbin.config import ConfigModel, field

RollingModelName = Literal["none", "constant_torque", "epsd", "liggghts_cdt"]
"""Rolling resistance laws by name: none, type A, type C, LIGGGHTS' cdt
(``soilbin.dem.contact.rolling``); here so that configs can name them without Numba."""


class Material(ConfigModel):
    """An isotropic elastic solid.

    Give ``youngs_modulus`` or ``shear_modulus`` (not both); the other follows from
    ``poisson_ratio`` via E = 2 G (1 + nu).
    """

    name: str = field(..., description="material name, used to refer to it")
    density: float = field(..., unit="kg/m^3", gt=0.0, le=30000.0,
                           description="solid (particle) density")
    poisson_ratio: float = field(..., unit="-", ge=0.0, lt=0.5, description="Poisson's ratio")
    youngs_modulus: float | None = field(None, unit="Pa", gt=0.0, description="Young's modulus")
    shear_modulus: float | None = field(None, unit="Pa", gt=0.0, description="shear modulus")
    yield_strength: float | None = field(
        None, unit="Pa", gt=0.0,
        description="yield strength Y for the hysteretic spring model (K1 = 5 R* min(Y1, Y2)); "
        "optional here, required by that model (the lab-test configs check it at load)")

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
