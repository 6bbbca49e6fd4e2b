"""SphState: the arrays of an SPH soil simulation that change from step to step."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class EnergyLedger:
    """Cumulative work terms since the start of a run [J] (per metre of thickness in 2D).

    Attributes
    ----------
    blade_work : float
        Work done by the blade drive on the soil through the contact (blade side,
        ``sum F . v_blade(contact point) dt``).
    contact_work_on_soil : float
        Work of the contact forces on the soil particles (``sum F . v_particle dt``);
        ``blade_work - contact_work_on_soil`` is dissipated in the contact (friction and
        penalty damping).
    gravity_work : float
        Work of gravity on the soil (= minus the change of potential energy).
    wall_work : float
        Work done on the soil by the stresses of the wall (dummy) particles.
    viscous_work : float
        Work of the artificial viscosity (negative: dissipated).
    artificial_stress_work : float
        Work of the artificial stress.
    damping_work : float
        Work of the background velocity damping (negative).
    plastic_work : float
        Energy dissipated by plasticity: over the steps a particle yields, the stress
        work minus the change of its stored elastic energy,
        ``V^n sigma^n : L dt - (V^{n+1} psi^{n+1} - V^n psi^n)`` (docs/sph.md, section 7).
    lost_energy : float
        Kinetic and elastic energy carried out of the bin by the soil particles that
        left it (``KIND_LOST``).
    """

    blade_work: float = 0.0
    contact_work_on_soil: float = 0.0
    gravity_work: float = 0.0
    wall_work: float = 0.0
    viscous_work: float = 0.0
    artificial_stress_work: float = 0.0
    damping_work: float = 0.0
    plastic_work: float = 0.0
    lost_energy: float = 0.0


@dataclass
class SphState:
    """Changing arrays; velocities are at the half step (leapfrog).

    Attributes
    ----------
    x : ndarray of shape (n, 3)
        Positions [m].
    v : ndarray of shape (n, 3)
        Velocities at t - dt/2 [m/s].
    rho : ndarray of shape (n,)
        Densities [kg/m^3].
    stress : ndarray of shape (n, 6)
        Cauchy stress, tension positive, Voigt ``xx, yy, zz, xy, yz, zx`` [Pa].
    plastic_strain : ndarray of shape (n,)
        Accumulated equivalent deviatoric plastic strain ``sum sqrt(2/3 de_p : de_p)`` [-].
    time : float
        Simulated time [s].
    step : int
        Number of steps taken.
    ledger : EnergyLedger
        Cumulative work terms.
    elastic_energy_initial, kinetic_energy_initial : float
        Elastic and kinetic energy at the start of the run [J].
    """

    x: np.ndarray
    v: np.ndarray
    rho: np.ndarray
    stress: np.ndarray
    plastic_strain: np.ndarray
    time: float = 0.0
    step: int = 0
    ledger: EnergyLedger = field(default_factory=EnergyLedger)
    elastic_energy_initial: float = 0.0
    kinetic_energy_initial: float = 0.0

    def copy(self) -> SphState:
        """A deep copy."""
        return SphState(x=self.x.copy(), v=self.v.copy(), rho=self.rho.copy(),
                        stress=self.stress.copy(), plastic_strain=self.plastic_strain.copy(),
                        time=self.time, step=self.step,
                        ledger=EnergyLedger(**vars(self.ledger)),
                        elastic_energy_initial=self.elastic_energy_initial,
                        kinetic_energy_initial=self.kinetic_energy_initial)
