"""SolverSPHCuda: the SPH soil solver on an NVIDIA GPU, with the drivers of
:mod:`soilbin.sph.kernels_cuda`.

The same step as :class:`soilbin.sph.solver.SolverSPH` (leapfrog, the same time-step
choice, neighbour rows within ``2h + skin`` rebuilt once a particle moved half the skin,
the same blow-up messages and the same energy ledger), with every particle array kept on
the device from the first :meth:`~SolverSPHCuda.step` on. Each step the host reads one
reduced row of 19 numbers (the ledger sums, the blade force and torque, the largest speed
and displacement, non-finite values, soil outside the bin) before the drift is committed;
that row gives the next step's time step and the rebuild decision. A step also sends the
blade pose (18 numbers) to the device, and a neighbour build reads back its longest row.

Between steps the arrays of the state on the host are stale: :meth:`sync` copies them back
(the energy methods and :func:`soilbin.sph.cutting.run_cut` do), and
``state.time``, ``state.step`` and ``state.ledger`` are always current. Changes made to
the host arrays of a state between its steps are not seen by the device (the solver
copies a state to the device only at its first step, and copies the previous state back
when it is given another one). A soil particle that leaves the bin is frozen on the host
by the CPU solver's own code, and the changed rows go back to the device.

Not supported: a periodic x axis (:class:`~soilbin.errors.InputError`; run those on the
CPU).
"""

from __future__ import annotations

import math

import numpy as np

from soilbin.dem.solver_cuda import (
    SIMULATOR_BLOCKS,
    SIMULATOR_THREADS,
    device_grid,
    require_cuda,
    sort_into_cells,
)
from soilbin.errors import InputError
from soilbin.sph.model import SphModel
from soilbin.sph.solver import SolverSPH
from soilbin.sph.state import SphState


class SolverSPHCuda(SolverSPH):
    """Weakly compressible elasto-plastic SPH for soil on a CUDA GPU.

    Parameters
    ----------
    model : SphModel
        Parameters and topology (no periodic axis).
    blade : soilbin.sph.blade_contact.BladeContact or None
        A rigid blade in penalty contact with the soil, or None.

    Raises
    ------
    DeviceError
        If no CUDA GPU (or enabled simulator) is available.
    InputError
        For a model with a periodic x axis.
    """

    def __init__(self, *, model: SphModel, blade=None) -> None:
        if model.periodic_length > 0.0:
            raise InputError(
                f"the CUDA SPH solver does not support a periodic x axis yet (periodic_length"
                f" = {model.periodic_length} m); run this model with device='cpu'")
        require_cuda()
        super().__init__(model=model, blade=blade)
        from numba import config

        self._simulated = bool(config.ENABLE_CUDASIM)
        self._d: dict | None = None
        self._bound: SphState | None = None  # the state whose arrays live on the device
        self._host_current = True
        self._rebuild = True
        self._speed2: float | None = None  # largest squared speed, from the last step
        self._width = self._max_neighbors

    def _launch(self, count: int, threads: int | None = None) -> tuple[int, int]:
        """(blocks, threads per block) for ``count`` items (kernels stride over them);
        ``threads`` defaults to :data:`soilbin.sph.kernels_cuda.THREADS`."""
        from soilbin.sph.kernels_cuda import THREADS

        if self._simulated:
            return SIMULATOR_BLOCKS, SIMULATOR_THREADS
        threads = threads or THREADS
        return max(1, -(-count // threads)), threads

    # -- transfers -----------------------------------------------------------------------
    def _bind(self, state: SphState) -> None:
        """Copy ``state`` and the model to the device and allocate the work arrays."""
        from numba import cuda

        from soilbin.dem.kernels_cuda import SCAN_TILE
        from soilbin.sph.kernels_cuda import TALLY

        model = self.model
        n = model.particle_count
        lo = state.x.min(axis=0) - self._search_radius
        hi = state.x.max(axis=0) + self._search_radius
        hi[2] += hi[2] - lo[2]  # room for heaped and thrown soil (beyond it cells clamp)
        grid_lo, cell_size, dims = device_grid(lo, hi, self._search_radius, n)
        cells = int(np.prod(dims))
        self._grid = (float(grid_lo[0]), float(grid_lo[1]), float(grid_lo[2]), cell_size,
                      int(dims[0]), int(dims[1]), int(dims[2]))
        self._cells = cells
        self._tiles = -(-cells // SCAN_TILE)
        from soilbin.cuda_reduction import REDUCE_BLOCKS

        blocks = REDUCE_BLOCKS if not self._simulated else SIMULATOR_BLOCKS
        d = {name: cuda.device_array(shape) for name, shape in (
            ("acc", (n, 3)), ("acc_visc", (n, 3)), ("acc_art", (n, 3)), ("acc_wall", (n, 3)),
            ("v_new", (n, 3)), ("rho_new", n), ("dplastic", n), ("x_ref", (n, 3)),
            ("tally", (n, TALLY)), ("partial", (blocks, TALLY)), ("total", (1, TALLY)))}
        d.update(
            mass=cuda.to_device(model.mass), kind=cuda.to_device(self.kind),
            bin_lo=cuda.to_device(np.asarray(model.bin_lo, float)),
            bin_hi=cuda.to_device(np.asarray(model.bin_hi, float)),
            acc_contact=cuda.to_device(np.zeros((n, 3))), art=cuda.to_device(np.zeros((n, 6))),
            # wall rows are never written by rate_pass; the blow-up check reads them
            stress_new=cuda.to_device(np.zeros((n, 6))),
            point=cuda.to_device(np.zeros((n, 3))), vblade=cuda.to_device(np.zeros((n, 3))),
            nb_index=cuda.device_array((n, self._width), np.int32),
            nb_count=cuda.device_array(n, np.int32), largest=cuda.device_array(1, np.int64),
            cell_of=cuda.device_array(n, np.int32),
            cell_count=cuda.to_device(np.zeros(cells, np.int32)),
            cell_start=cuda.device_array(cells + 1, np.int32),
            cell_items=cuda.device_array(n, np.int32),
            tile_sums=cuda.device_array(self._tiles, np.int32),
            tile_start=cuda.device_array(self._tiles, np.int32),
            gate=cuda.to_device(np.ones(1)))  # the DEM cell sort runs if gate[0] > 0
        for name in ("x", "v", "rho", "stress", "plastic_strain"):
            d[name] = cuda.to_device(np.ascontiguousarray(getattr(state, name), float))
        d["position"] = d["x"]  # the name the DEM cell sort reads
        if self.blade is not None:
            g = self.blade.geometry_arrays()
            self._blade_cell = float(g["grid_cell"])
            d.update(tri=cuda.to_device(g["tri"]), tri_normal=cuda.to_device(g["normal"]),
                     grid_lo=cuda.to_device(g["grid_lo"]), grid_n=cuda.to_device(g["grid_n"]),
                     cell_start_tri=cuda.to_device(g["cell_start"]),
                     cell_tris=cuda.to_device(np.resize(g["cell_tris"],
                                                        max(1, g["cell_tris"].size))),
                     pose=cuda.to_device(np.zeros(18)))
        self._d = d
        self._bound = state
        self._host_current = True
        self._rebuild = True
        self._speed2 = None

    device = "cuda"

    def _restore_rows(self, x_ref: np.ndarray) -> None:
        """Nothing: the device builds its rows afresh at its first step (a superset of
        the pairs in reach, so the same physics, but not the same order of the sums)."""

    def sync(self, state: SphState) -> None:
        """Copy the particle arrays of ``state`` back from the device (in place)."""
        if state is not self._bound or self._host_current:
            return
        for name in ("x", "v", "rho", "stress", "plastic_strain"):
            self._d[name].copy_to_host(getattr(state, name))
        self._host_current = True

    # -- energies and time step read the host arrays -------------------------------------
    def kinetic_energy(self, state: SphState) -> float:
        """Kinetic energy of the soil at the half step [J]."""
        self.sync(state)
        return super().kinetic_energy(state)

    def elastic_energy(self, state: SphState) -> float:
        """Elastic strain energy of the soil [J]."""
        self.sync(state)
        return super().elastic_energy(state)

    def potential_energy(self, state: SphState) -> float:
        """Gravitational potential energy of the soil [J]."""
        self.sync(state)
        return super().potential_energy(state)

    def stable_time_step(self, state: SphState) -> float:
        """Largest stable time step for the current state [s] (the largest speed comes
        from the last step's reduction; the host arrays are read only before it)."""
        if state is not self._bound or self._speed2 is None:
            self.sync(state)
            return super().stable_time_step(state)
        return self._time_step_limit(math.sqrt(self._speed2))

    # -- one step ------------------------------------------------------------------------
    def _build_rows(self) -> None:
        """Neighbour rows on the device; rows too short for a particle are widened."""
        from numba import cuda

        from soilbin.sph import kernels_cuda as k

        d, n = self._d, self.model.particle_count
        sort_into_cells(d, n, self._grid, self._cells, self._tiles, (d["gate"], 0.0),
                        self._launch, self._simulated)
        while True:
            d["largest"].copy_to_device(np.zeros(1, np.int64))
            k.fill_rows[self._launch(n)](
                d["x"], d["kind"], n, self._search_radius ** 2, *self._grid, d["cell_start"],
                d["cell_items"], self._width, d["nb_index"], d["nb_count"], d["largest"])
            largest = int(d["largest"].copy_to_host()[0])
            if largest <= self._width:
                break
            self._width = largest + 8
            d["nb_index"] = cuda.device_array((n, self._width), np.int32)
        k.copy_positions[self._launch(n)](d["x"], n, d["x_ref"])
        self._rebuild = False
        self.neighbor_builds += 1

    def _reduce(self) -> np.ndarray:
        """The step's tally summed and maximised over the particles (one host read)."""
        from soilbin.cuda_reduction import REDUCE_THREADS, reduce_on_device
        from soilbin.sph.kernels_cuda import T_SUMS

        d = self._d
        reduce_on_device(d["tally"], self.model.particle_count, T_SUMS, d["partial"],
                         d["total"], SIMULATOR_THREADS if self._simulated else REDUCE_THREADS)
        return d["total"].copy_to_host()[0]

    def step(self, state: SphState, dt: float | None = None) -> float:
        """Advance ``state`` by one time step on the device.

        Parameters
        ----------
        state : SphState
            The state to advance; copied to the device on its first step (its arrays
            on the host are then stale until :meth:`sync`).
        dt : float or None
            Time step [s]; None takes :meth:`stable_time_step`. A larger value than the
            stable one is refused.

        Returns
        -------
        float
            The time step taken [s].
        """
        from soilbin.sph import kernels_cuda as k

        if state is not self._bound:
            if self._bound is not None:
                self.sync(self._bound)  # the state left behind gets its arrays back
            self._bind(state)
        model, d = self.model, self._d
        num, soil, h = model.numerics, model.soil, model.smoothing_length
        n = model.particle_count
        dt = self._time_step(state, dt)
        if self._rebuild:
            self._build_rows()
        gx, gy, gz = (float(c) for c in model.gravity)
        g = math.sqrt(gx * gx + gy * gy + gz * gz)
        unit = (gx / g, gy / g, gz / g) if g > 0.0 else (0.0, 0.0, 0.0)
        rows = (d["nb_index"], d["nb_count"], n, num.kernel_id, h)
        launch = self._launch(n)
        k.wall_stress_extrapolate[launch](d["x"], d["rho"], d["stress"], d["kind"], *rows,
                                          model.dim, gx, gy, gz, *unit,
                                          model.wall_lateral_ratio)
        if num.artificial_stress > 0.0:  # else "art" stays zero
            k.artificial_stress_all[launch](d["stress"], d["rho"], n, num.artificial_stress,
                                            d["art"])
        k.force_pass[launch](
            d["x"], d["v"], d["rho"], d["mass"], d["stress"], d["art"], d["kind"], *rows,
            model.dim, soil.wave_speed, num.viscosity_alpha, num.viscosity_beta,
            num.artificial_stress_exponent, self._w_dx, d["acc"], d["acc_visc"],
            d["acc_art"], d["acc_wall"])
        centre = np.zeros(3)
        if self.blade is not None:
            b = self.blade
            rot, centre = b.pose(state.time)
            d["pose"].copy_to_device(np.concatenate(
                [rot.ravel(), centre, b.velocity, b.axis * b.angular_speed]))
            k.blade_contact[launch](
                d["x"], d["v"], d["mass"], d["kind"], n, d["pose"], d["tri"], d["tri_normal"],
                d["grid_lo"], self._blade_cell, d["grid_n"], d["cell_start_tri"], d["cell_tris"],
                b.contact_radius, b.reach, b.stiffness, b.damping_ratio, b.mu_static, b.mu_dynamic,
                b.friction_decay, dt, model.dim, d["acc_contact"], d["point"], d["vblade"])
        k.kick[launch](d["v"], d["acc"], d["acc_contact"], d["acc_visc"], d["acc_art"],
                       d["acc_wall"], d["point"], d["vblade"], d["mass"], d["kind"], n, gx, gy,
                       gz, num.damping, dt, model.dim, float(centre[0]), float(centre[1]),
                       float(centre[2]), d["v_new"], d["tally"])
        dp_alpha, dp_k, dp_alpha_psi = soil.dp_constants()
        k.rate_pass[launch](
            d["x"], d["v_new"], d["rho"], d["mass"], d["stress"], d["kind"], *rows, dt,
            soil.yield_model, soil.lode_id, soil.bulk_modulus, soil.shear_modulus,
            math.sin(soil.friction_angle), math.cos(soil.friction_angle),
            math.sin(soil.dilatancy_angle), soil.cohesion, soil.ahyp, dp_alpha, dp_k,
            dp_alpha_psi, soil.tension_cutoff, d["x_ref"], d["bin_lo"], d["bin_hi"], model.dim,
            d["rho_new"], d["stress_new"], d["dplastic"], d["tally"])
        total = self._reduce()
        c = soil.wave_speed
        if total[k.T_BAD] > 0.0 or total[k.T_SPEED2] > (0.5 * c) ** 2:
            # the CPU solver's diagnosis, on the state before this step
            self.sync(state)
            d["v_new"].copy_to_host(self._v_new)
            d["stress_new"].copy_to_host(self._stress_new)
            self._check(state, dt)
        led = state.ledger
        led.gravity_work += dt * float(total[k.T_GRAVITY])
        led.contact_work_on_soil += dt * float(total[k.T_CONTACT])
        led.damping_work += dt * float(total[k.T_DAMPING])
        led.viscous_work += dt * float(total[k.T_VISCOUS])
        led.artificial_stress_work += dt * float(total[k.T_ARTIFICIAL])
        led.wall_work += dt * float(total[k.T_WALL])
        led.plastic_work += float(total[k.T_PLASTIC])
        if self.blade is not None:
            led.blade_work += dt * float(total[k.T_BLADE_POWER])
            self.blade_force = np.array(total[k.T_FORCE:k.T_FORCE + 3], float)
            self.blade_torque = np.array(total[k.T_TORQUE:k.T_TORQUE + 3], float)
        k.commit[launch](d["x"], d["v"], d["rho"], d["stress"], d["plastic_strain"], d["kind"],
                         n, d["v_new"], d["rho_new"], d["stress_new"], d["dplastic"], dt)
        self._host_current = False
        self.last_elastic_energy = float(total[k.T_ELASTIC])
        state.time += dt
        state.step += 1
        self._speed2 = float(total[k.T_SPEED2])
        self._rebuild = total[k.T_MOVED2] >= (0.5 * self._skin) ** 2
        if total[k.T_OUTSIDE] > 0.0:
            self.sync(state)
            self._remove_lost(state)  # the CPU solver's own bookkeeping, on the host
            for name in ("v", "stress"):
                d[name].copy_to_device(getattr(state, name))
            d["kind"].copy_to_device(self.kind)
            self._speed2 = None  # the lost particles' speeds are gone: read the host's
            self._rebuild = True
        return dt
