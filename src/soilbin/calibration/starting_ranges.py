"""Suggested starting factor ranges when a campaign file gives none.

As EDEM's GEMM database does, soilbin proposes a first design region from the target
angle and the particle size. Two published relations are used; both only *centre* the
region, the designed runs then do the calibration.

Angle of repose: Zhou, Xu, Yu and Zulli (2002), "An experimental and numerical study of
the angle of repose of coarse spheres", Powder Technology 125: 45-54. Their DEM
correlation for the angle of repose of mono-sized spheres is

    theta = 68.61 mu_s^0.27 mu_r^0.22 d^-0.2      [deg]

with the sliding friction mu_s [-], the rolling friction coefficient mu_r as a length
[mm] and the particle diameter d [mm]. soilbin's (EDEM's) rolling friction is
dimensionless, mu_r' = mu_r / R, so with d = 2R:

    theta = 68.61 * 2^-0.2 * mu_s^0.27 mu_r'^0.22 R_mm^0.02      [deg]

The correlation was fitted for spheres; soil clumps interlock, so the centre is only a
starting point. Restitution hardly changes the angle (Zhou et al. 2001, Phys. Rev. E 64,
021301), so it gets a wide fixed range. The suggestion holds mu_s at a typical soil value
(0.5) and solves the correlation for mu_r' (clipped to [0.02, 0.4]), then spans +-50 %
around both.

Sliding angle: Coulomb friction on an inclined plane, theta = atan(mu_s); the static
friction range is tan(theta) +-30 % (clumps may roll or tip, and rolling friction adds),
rolling friction 0.04-0.20 and restitution 0.28-0.60 (the reference study's Table 2
spans for soil-65Mn).
"""

from __future__ import annotations

import math

ZHOU_COEFFICIENT = 68.61
"""Prefactor of the Zhou et al. (2002) correlation [deg]."""
ZHOU_EXPONENTS = (0.27, 0.22, -0.2)
"""Exponents of mu_s, mu_r [mm] and d [mm] in the Zhou et al. (2002) correlation."""


def zhou_repose_angle_deg(*, static_friction: float, rolling_friction: float,
                          particle_radius: float) -> float:
    """Angle of repose from the Zhou et al. (2002) correlation [deg].

    Parameters
    ----------
    static_friction : float
        Sliding friction coefficient mu_s [-].
    rolling_friction : float
        Dimensionless rolling friction coefficient mu_r' (EDEM convention) [-].
    particle_radius : float
        Particle radius R [m].

    Examples
    --------
    >>> round(zhou_repose_angle_deg(static_friction=0.5, rolling_friction=0.1,
    ...                             particle_radius=0.004), 1)
    30.7
    """
    radius_mm = particle_radius * 1e3
    a, b, c = ZHOU_EXPONENTS
    return (ZHOU_COEFFICIENT * static_friction**a * (rolling_friction * radius_mm) ** b
            * (2.0 * radius_mm) ** c)


def suggest_repose_ranges(*, target_deg: float, particle_radius: float,
                          static_friction: float = 0.5) -> dict[str, tuple[float, float]]:
    """Starting ranges (low, high) for an angle-of-repose design.

    Parameters
    ----------
    target_deg : float
        Target angle of repose [deg].
    particle_radius : float
        Particle radius [m].
    static_friction : float
        Centre of the static friction range [-].

    Returns
    -------
    dict
        ``restitution``, ``rolling_friction``, ``static_friction``: (low, high) [-].
    """
    a, b, c = ZHOU_EXPONENTS
    radius_mm = particle_radius * 1e3
    # solve theta = K mu_s^a (mu_r' R)^b (2R)^c for mu_r'
    rest = ZHOU_COEFFICIENT * static_friction**a * (2.0 * radius_mm) ** c
    rolling = (target_deg / rest) ** (1.0 / b) / radius_mm
    rolling = min(max(rolling, 0.02), 0.4)
    return {"restitution": (0.2, 0.7),
            "rolling_friction": (round(0.5 * rolling, 4), round(1.5 * rolling, 4)),
            "static_friction": (round(0.5 * static_friction, 4),
                                round(1.5 * static_friction, 4))}


def suggest_slip_ranges(*, target_deg: float) -> dict[str, tuple[float, float]]:
    """Starting ranges (low, high) for a tilting-plate slip design (Coulomb slope).

    ``target_deg`` is the slip angle in degrees; static friction spans 0.7 to 1.3 times
    tan(target_deg) (tan 26.98 deg = 0.50909), rounded to 4 decimals.

    Examples
    --------
    >>> suggest_slip_ranges(target_deg=26.98)["static_friction"]
    (0.3564, 0.6618)
    """
    mu = math.tan(math.radians(target_deg))
    return {"restitution": (0.28, 0.6), "rolling_friction": (0.04, 0.2),
            "static_friction": (round(0.7 * mu, 4), round(1.3 * mu, 4))}
