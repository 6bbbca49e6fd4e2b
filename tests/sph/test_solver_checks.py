"""Solver guards: the time-step limit and the blow-up diagnosis."""

import math

import numpy as np
import pytest

from soilbin.errors import InputError, SimulationError
from soilbin.sph.boundaries import build_soil_box
from soilbin.sph.model import NumericalParameters, SoilParameters
from soilbin.sph.solver import SolverSPH


def _column(cfl=0.2):
    soil = SoilParameters(density=1800.0, youngs_modulus=2e6, poisson_ratio=0.3,
                          friction_angle=math.radians(30))
    return build_soil_box(dim=2, length=0.1, height=0.05, spacing=0.01, soil=soil,
                          numerics=NumericalParameters(cfl=cfl), periodic_x=True)


def test_time_step_is_the_cfl_limit_and_larger_steps_are_refused():
    model, state = _column()
    solver = SolverSPH(model=model)
    solver.start(state)
    c = model.soil.wave_speed
    assert solver.stable_time_step(state) == pytest.approx(0.2 * 0.012 / c, rel=1e-12)
    with pytest.raises(SimulationError, match="exceeds the stable limit"):
        solver.step(state, dt=2.0 * solver.stable_time_step(state))


def test_blow_up_names_particle_time_and_cause():
    # cfl = 3 is far beyond the explicit stability limit: the run must stop with a
    # diagnosis, not run on with NaNs
    model, state = _column(cfl=3.0)
    solver = SolverSPH(model=model)
    solver.start(state)
    with pytest.raises(SimulationError) as exc:
        for _ in range(2000):
            solver.step(state)
    msg = str(exc.value)
    assert "particle" in msg and "t =" in msg and ("likely cause" in msg or "blew up" in msg)


def test_geostatic_column_stays_at_rest():
    # the geostatic start with elastic K0 is an equilibrium: after 200 steps the speeds
    # stay far below the 1 mm/s a settling column would reach (rho g H / (rho c) ~ 0.02 m/s)
    model, state = _column()
    solver = SolverSPH(model=model)
    solver.start(state)
    for _ in range(200):
        solver.step(state)
    assert np.abs(state.v).max() < 2e-3


def test_walls_extrapolate_with_the_initial_k0():
    """The walls continue the soil's lateral stress with the K0 the soil started with
    (Jaky's 1 - sin phi in sph-cut), not the elastic nu / (1 - nu): the soil at rest
    sees the same ratio beyond the wall as inside. Until 2026-12-25 the walls used
    0.43 against the soil's 0.5."""
    soil = SoilParameters(density=1800.0, youngs_modulus=2e6, poisson_ratio=0.3,
                          friction_angle=math.radians(30))
    k0 = 1.0 - math.sin(soil.friction_angle)
    model, state = build_soil_box(dim=2, length=0.1, height=0.05, spacing=0.01, soil=soil,
                                  numerics=NumericalParameters(), k0=k0)
    assert model.wall_lateral_ratio == pytest.approx(0.5)
    solver = SolverSPH(model=model)
    solver.start(state)
    solver.step(state)  # the wall stresses of the step, from the initial soil stress
    wall = (model.kind == 1) & (np.abs(state.stress[:, 2]) > 1.0)
    assert wall.sum() > 20
    ratio = state.stress[wall, 0] / state.stress[wall, 2]
    np.testing.assert_allclose(ratio, k0, rtol=1e-9)
    # without a k0 the initial state and the walls are both elastic
    model, _ = build_soil_box(dim=2, length=0.1, height=0.05, spacing=0.01, soil=soil,
                              numerics=NumericalParameters())
    assert model.wall_lateral_ratio == pytest.approx(0.3 / 0.7)


def test_soil_parameters_refuse_nonsense():
    with pytest.raises(InputError, match="poisson_ratio"):
        SoilParameters(density=1800, youngs_modulus=1e6, poisson_ratio=210, friction_angle=0.5)
    with pytest.raises(InputError, match="ahyp"):
        SoilParameters(density=1800, youngs_modulus=1e6, poisson_ratio=0.3,
                       friction_angle=0.5, cohesion=1000, ahyp=5000, yield_model=1)


def test_soil_that_leaves_the_bin_is_frozen_and_its_energy_booked():
    """Soil flowing off the open end of a bin falls below the floor. Each such particle
    becomes KIND_LOST: no velocity, no stress, in no neighbour row, and frozen where it
    left; the energy it carried goes to the ledger, so the balance still closes (without
    that term it would be off by the whole fall)."""
    from dataclasses import replace

    from soilbin.sph.model import KIND_LOST, KIND_SOIL
    from soilbin.sph.results import energy_totals

    soil = SoilParameters(density=1800.0, youngs_modulus=2e6, poisson_ratio=0.3,
                          friction_angle=math.radians(20))
    model, state = build_soil_box(dim=2, length=0.1, height=0.05, spacing=0.01, soil=soil,
                                  numerics=NumericalParameters(cfl=0.2), wall_x_max=False)
    # 2 wall layers (20 mm) and 2h (24 mm) outside the floor; 2h past its open end
    np.testing.assert_allclose(model.bin_lo, [-0.044, -np.inf, -0.044])
    np.testing.assert_allclose(model.bin_hi, [0.124, np.inf, np.inf])
    solver = SolverSPH(model=model)
    solver.start(state)
    e0 = energy_totals(solver=solver, state=state)
    while solver.lost_count < 3 and state.time < 0.4:
        solver.step(state)
    assert solver.lost_count >= 3
    lost = np.flatnonzero(solver.kind == KIND_LOST)
    assert lost.size == solver.lost_count and (model.kind[lost] == KIND_SOIL).all()
    frozen = state.x[lost].copy()
    for _ in range(50):
        solver.step(state)
    lost = lost[np.isin(lost, np.flatnonzero(solver.kind == KIND_LOST))]
    np.testing.assert_array_equal(state.x[lost], frozen)
    assert (state.v[lost] == 0.0).all() and (state.stress[lost] == 0.0).all()
    assert (frozen[:, 0] > model.bin_hi[0]).all()  # off the open end
    nb_index, nb_count = solver._neighbors(state)
    assert (nb_count[lost] == 0).all()
    rows = [nb_index[i, :nb_count[i]] for i in range(len(nb_count))]
    assert not np.isin(lost, np.concatenate(rows)).any()
    soil_now = solver.kind == KIND_SOIL
    assert (state.x[soil_now, 0] <= model.bin_hi[0]).all()
    assert (state.x[soil_now, 2] >= model.bin_lo[2]).all()

    e1 = energy_totals(solver=solver, state=state)
    assert e1.lost_energy > 0.1 * (e1.gravity_work - e0.gravity_work)
    assert e1.balance_residual(initial=e0) < 1e-3
    assert replace(e1, lost_energy=0.0).balance_residual(initial=e0) > 0.1


@pytest.mark.parametrize("dt", [0.0, -1e-4, float("nan")])
def test_a_step_of_zero_negative_or_nan_dt_is_refused(dt):
    # dt = 0 would loop for ever in a `while time < duration` loop
    model, state = _column()
    solver = SolverSPH(model=model)
    solver.start(state)
    with pytest.raises(InputError, match=rf"^dt = {dt:g} s: must be > 0 \(None takes "
                       r"the stable step "):
        solver.step(state, dt=dt)
    assert state.time == 0.0 and state.step == 0


@pytest.mark.parametrize(("field", "value", "rule"), [
    ("cfl", 0.0, "> 0"), ("cfl", -0.2, "> 0"), ("cfl", float("nan"), "> 0"),
    ("smoothing_ratio", 0.0, "> 0"), ("damping", -50.0, ">= 0 (1/s)"),
    ("viscosity_alpha", -1.0, ">= 0"), ("viscosity_beta", float("nan"), ">= 0"),
    ("artificial_stress", -0.5, ">= 0"), ("artificial_stress_exponent", 0.0, "> 0")])
def test_numerical_parameters_out_of_range_are_refused(field, value, rule):
    with pytest.raises(InputError) as exc:
        NumericalParameters(**{field: value})
    assert str(exc.value) == f"numerics.{field} = {value:g}: must be finite and {rule}"


def test_an_unknown_kernel_id_is_refused():
    with pytest.raises(InputError, match=r"numerics.kernel_id = 7: must be 0 \(cubic "
                       r"spline\) or 1 \(Wendland C2\)"):
        NumericalParameters(kernel_id=7)
