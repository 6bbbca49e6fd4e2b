"""SolverDEM: advances a DemState; the only place that launches kernels.

One velocity-Verlet step (LIGGGHTS ``nve/sphere``)::

    v += dt/2 F/m,  w += dt/2 T/I,  x += dt v      (kick-drift, with health checks)
    rebuild the Verlet list if a particle moved more than skin/2
    F, T = forces(x, v, w)                          (updates contact history)
    v += dt/2 F/m,  w += dt/2 T/I                   (kick)

The semi-implicit Euler step computes F, T first, then v += dt F/m, x += dt v. Damping
forces use the velocity at the time they are evaluated (for Verlet, the half-step one).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Literal

import numpy as np

from soilbin.dem import kernels_cpu
from soilbin.dem.kernel_args import KernelView
from soilbin.dem.neighbors import LateParticles, initial_slots, late_particles_for, rebuild
from soilbin.dem.state import DemState, NeighborList, history_width
from soilbin.dem.timestep import choose_time_step, critical_time_step
from soilbin.errors import InputError, SimulationError

IntegratorName = Literal["verlet", "euler"]


def make_solver(model, *, device: str = "cpu", dt: float | None = None,
                integrator: IntegratorName = "verlet", skin: float | None = None,
                speed_limit: float | None = None, threads: int | None = None):
    """A solver for ``device`` ("cpu": :class:`SolverDEM`; "cuda": the numba-cuda driver).

    Raises
    ------
    InputError
        For an unknown device.
    DeviceError
        For "cuda" without a CUDA GPU (the message says what to do).
    """
    if device == "cpu":
        return SolverDEM(model, dt=dt, integrator=integrator, skin=skin,
                         speed_limit=speed_limit, threads=threads)
    if device == "cuda":
        from soilbin.dem.solver_cuda import SolverDEMCuda, require_cuda

        require_cuda()
        return SolverDEMCuda(model, dt=dt, integrator=integrator, skin=skin,
                             speed_limit=speed_limit)
    raise InputError(f"device = {device!r}: must be 'cpu' or 'cuda'")


def skin_and_speed_limit(model, skin: float | None,
                         speed_limit: float | None) -> tuple[float, float]:
    """The Verlet skin [m] and blow-up speed limit [m/s], with their defaults.

    Skin: half the smallest radius. Speed limit: ten times the free-fall speed across the
    domain plus the fastest wall, and at least 50 m/s.
    """
    skin = 0.5 * float(model.radius.min()) if skin is None else float(skin)
    if not (skin > 0 and math.isfinite(skin)):
        raise InputError(f"skin = {skin!r} m: must be a finite length > 0 m")
    if speed_limit is not None and not float(speed_limit) > 0:
        raise InputError(f"speed_limit = {speed_limit!r} m/s: must be > 0 m/s "
                         "(omit it for the default)")
    if speed_limit is None:
        height = float(np.max(model.domain_hi - model.domain_lo))
        g = float(np.linalg.norm(model.gravity))
        wall_speed = float(np.abs(model.wall_velocity).max()) if model.wall_count else 0.0
        speed_limit = max(50.0, 10.0 * (math.sqrt(2.0 * g * height) + wall_speed))
    return skin, float(speed_limit)


def check_run_arguments(steps, callback_every) -> None:
    """Refuse a ``run`` of ``steps`` that is no whole number >= 0, or a ``callback_every``
    that is no whole number >= 0 (shared by the CPU and CUDA solvers)."""
    if not is_whole_number(steps) or steps < 0:
        raise InputError(f"steps = {steps!r}: must be a whole number >= 0")
    if not is_whole_number(callback_every) or callback_every < 0:
        raise InputError(f"callback_every = {callback_every!r}: must be a whole number "
                         ">= 0 steps (0: never)")


def is_whole_number(value) -> bool:
    """An int or NumPy integer, not a bool (``True`` would run one step silently)."""
    return isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))


class SolverDEM:
    """Advance a DEM state in time on the CPU.

    Parameters
    ----------
    model : DemModel
        The scene.
    dt : float, optional
        Time step [s]; checked against the critical step. Default: 20 % of it.
    integrator : {"verlet", "euler"}
        Velocity Verlet (default) or semi-implicit Euler.
    skin : float, optional
        Verlet skin [m], finite and > 0. Default: half the smallest radius. A state whose
        list was built with another skin (a loaded restart) gets a list of this skin at
        its first step, contact history kept.
    speed_limit : float, optional
        A particle faster than this stops the run as a blow-up [m/s], > 0. Default: ten
        times the free-fall speed across the domain, and at least 50 m/s.
    threads : int, optional
        Numba threads (default: all cores).
    """

    def __init__(self, model, *, dt: float | None = None, integrator: IntegratorName = "verlet",
                 skin: float | None = None, speed_limit: float | None = None,
                 threads: int | None = None) -> None:
        from soilbin.numba_setup import set_thread_count

        if integrator not in ("verlet", "euler"):
            raise InputError(f"integrator = {integrator!r}: must be 'verlet' or 'euler'")
        self.model = model
        # the model's arrays as the kernels take them (writeable owners: fast to pass)
        self._kernel_model = KernelView(model)
        self.dt = choose_time_step(model, dt)
        self.critical_dt = critical_time_step(model)
        self.integrator = integrator
        self.skin, self.speed_limit = skin_and_speed_limit(model, skin, speed_limit)
        self.threads = set_thread_count(threads)
        # the force pass compiled for this model's laws and history width
        self._history_width = history_width(model)
        self._force_pass = kernels_cpu.force_pass(model.normal_model, model.rolling_model,
                                                  self._history_width)
        self._health = np.zeros((kernels_cpu.REDUCTION_CHUNKS, 4))
        self._spare: NeighborList | None = None
        # scratch of the force pass: the late particles of the current blocks and their
        # reactions' buffer (set with the blocks), their own contact sums
        self._late: LateParticles | None = None
        self._own = np.zeros((0, 6))
        # plane walls each sphere may touch until the next build, for the list it names
        self._wall_near = np.zeros(0, np.int64)
        self._wall_near_of: NeighborList | None = None
        self._wall_near_builds = -1
        # blocks of the force pass (one per thread; the result does not depend on them),
        # cut to equal time at every neighbour build (kernels_cpu.force_blocks): the
        # ticks each block took since the last cut correct each particle's estimated work
        self._blocks = self.threads
        self._block_start = np.zeros(2, np.int64)
        self._block_ticks = np.zeros(1, np.int64)
        self._work_scale = np.ones(model.particle_count)
        self._block_of: NeighborList | None = None  # the list they were cut for
        self._block_key: tuple | None = None

    # -- kernels ---------------------------------------------------------------------
    def _ensure_neighbors(self, state: DemState) -> None:
        if state.neighbors is None or state.neighbors.index.shape[0] != self.model.particle_count:
            empty = NeighborList.empty(self.model.particle_count,
                                       initial_slots(self.model.radius, self.skin), self.skin,
                                       width=history_width(self.model))
            state.neighbors = rebuild(state.position, self._kernel_model.radius, empty,
                                      body=self._kernel_model.body)
            if state.meshes is not None:
                state.meshes.gather_due = True  # mesh candidates follow the Verlet list
        elif state.neighbors.skin != self.skin:
            # a list built with another skin (a loaded state, another solver): the rebuild
            # test uses this solver's skin, so the list must reach as far (history kept)
            state.neighbors = rebuild(state.position, self._kernel_model.radius,
                                      state.neighbors, body=self._kernel_model.body,
                                      skin=self.skin)
            if state.meshes is not None:
                state.meshes.gather_due = True
        if self.model.mesh_count and state.meshes is None:
            from soilbin.dem.geometry import MeshContactSet

            # a new set gathers at its first use (gather_due)
            state.meshes = MeshContactSet(self.model.meshes, self.model.particle_count,
                                          history_width(self.model))

    def _rebuild(self, state: DemState) -> None:
        old = state.neighbors
        state.neighbors = rebuild(state.position, self._kernel_model.radius, old, self._spare,
                                  body=self._kernel_model.body)
        self._spare = old
        if state.meshes is not None:
            state.meshes.list_rebuilt = True  # each mesh checks its candidates' slack

    def _forces(self, state: DemState, time: float) -> None:
        """Forces at the current positions, the meshes posed at ``time`` [s]."""
        m, nb = self._kernel_model, state.neighbors
        if self._own.shape[0] != m.particle_count:
            self._own = np.zeros((m.particle_count, 6))
            self._wall_near = np.zeros(m.particle_count, np.int64)
        if self._wall_near_of is not nb or self._wall_near_builds != nb.builds:
            # a new list (a rebuild, another state, a loaded checkpoint)
            kernels_cpu.near_walls(nb.position_at_build, m.radius, nb.skin, m.wall_point,
                                   m.wall_normal, state.wall_history, self._wall_near)
            self._wall_near_of, self._wall_near_builds = nb, nb.builds
        if self._block_of is not nb or self._block_key != (nb.builds, self._blocks):
            self._cut_blocks(state.position, nb)
        if nb.width != self._history_width or (
                state.wall_history.shape[2] != self._history_width):
            raise InputError(
                f"contact history of {nb.width} columns (walls "
                f"{state.wall_history.shape[2]}): this model's laws need "
                f"{self._history_width} (a state made for another model?)")
        late = self._late
        self._force_pass(
            state.position, state.velocity, state.angular_velocity, m.radius, m.mass,
            m.inertia, m.gravity_mass, m.material, m.pair_table, nb.history_start,
            nb.partner, nb.history, m.wall_point, m.wall_normal, m.wall_velocity, m.wall_material,
            state.wall_history, m.gravity, m.no_pull, self.dt, self._block_start, late.flag,
            late.slot, late.particles, late.start, late.buffer, self._own, self._wall_near,
            state.force, state.torque, self._block_ticks)
        if state.meshes is not None:
            state.meshes.update_candidates(state.position, m.radius, self.skin, time,
                                           position_at_build=nb.position_at_build)
            state.meshes.compute(m, state, self.dt, time)
        state.forces_current = True

    def _cut_blocks(self, position: np.ndarray, nb: NeighborList) -> None:
        """Cut the force pass into blocks for the list ``nb`` and mark its late particles."""
        n = self.model.particle_count
        old_start, old_ticks = self._block_start, self._block_ticks
        old_late = self._late.flag if self._late is not None else np.zeros(n, np.uint8)
        self._block_start = np.zeros(self._blocks + 1, np.int64)
        self._block_start[-1] = n
        self._block_ticks = np.zeros(self._blocks, np.int64)
        if self._blocks > 1:
            kernels_cpu.force_blocks(position, self._kernel_model.radius, nb.index, nb.count,
                                     nb.owned, self._blocks, old_start, old_late,
                                     old_ticks, self._work_scale, self._block_start)
        self._late = late_particles_for(nb, self._block_start)
        self._block_of, self._block_key = nb, (nb.builds, self._blocks)

    def _kick_drift(self, state: DemState, dt_kick: float, dt_drift: float,
                    dt_close: float = 0.0) -> float:
        """Kick and drift; return the largest squared displacement since the build.

        ``dt_close`` [s]: a pending closing half kick, applied first in the same pass.
        """
        m = self._kernel_model
        if m.clump_count:
            kernels_cpu.clump_kick_drift(
                state.clump_position, state.clump_velocity, state.clump_quaternion,
                state.clump_momentum, m.clump_mass, m.clump_inertia, m.clump_sphere_start,
                m.clump_sphere_index, m.clump_body_offset, state.position, state.velocity,
                state.angular_velocity, state.force, state.torque, m.gravity, dt_close,
                dt_kick, dt_drift)
        moved2, speed2, bad, outside = kernels_cpu.kick_drift(
            state.position, state.velocity, state.angular_velocity, state.force, state.torque,
            m.inv_mass, m.inv_inertia, dt_close, dt_kick, dt_drift,
            state.neighbors.position_at_build, m.domain_lo, m.domain_hi, self._health)
        if bad > 0 or outside > 0 or speed2 > self.speed_limit**2:
            self._raise_blow_up(state)
        return moved2

    def _raise_blow_up(self, state: DemState, peak_speed: float | None = None,
                       window: int = 1) -> None:
        """Raise the blow-up diagnosis of ``state``.

        ``peak_speed`` [m/s]: the largest speed seen in the last ``window`` steps (the GPU
        checks only every few steps, so the fastest particle may have slowed since).
        """
        m = self.model
        x, v = state.position, state.velocity
        finite = np.all(np.isfinite(x), axis=1) & np.all(np.isfinite(v), axis=1)
        finite &= np.all(np.isfinite(state.angular_velocity), axis=1)
        outside = np.any((x < m.domain_lo) | (x > m.domain_hi), axis=1)
        speed = np.linalg.norm(np.where(np.isfinite(v), v, 0.0), axis=1)
        seen = ""
        if not finite.all():
            i = int(np.flatnonzero(~finite)[0])
            what = "has a non-finite position, velocity or angular velocity"
        elif outside.any():
            i, what = int(np.flatnonzero(outside)[0]), "left the domain"
        else:
            i = int(np.argmax(speed))
            what = f"moves at {speed[i]:.4g} m/s, above the speed limit {self.speed_limit:.4g} m/s"
            if peak_speed is not None and not speed[i] > self.speed_limit:
                # what tripped the check came and went between two checks: name the
                # fastest particle now, and say what was seen (perhaps by another one)
                what = f"is the fastest at this step, at {speed[i]:.4g} m/s"
                if peak_speed > self.speed_limit:
                    seen = (f" A particle reached {peak_speed:.4g} m/s within the last "
                            f"{window} steps, above the speed limit {self.speed_limit:.4g} m/s.")
                else:
                    seen = (" A particle left the domain or had a non-finite value within the "
                            f"last {window} steps.")
        ratio = self.dt / self.critical_dt.seconds
        if ratio > 0.5:
            cause = (f"the time step {self.dt:.4g} s is {ratio * 100:.0f} % of the critical step "
                     f"{self.critical_dt.seconds:.4g} s: reduce it")
        elif outside.any() and finite.all():
            cause = "a particle escaped: a missing wall, or an explosive overlap"
        else:
            cause = ("an explosive overlap (particles created overlapping, a stiff wall moving "
                     "too fast), or a contact stiffer than the time step allows")
        raise SimulationError(
            f"blow-up at step {state.step} (t = {state.time:.6g} s): particle {i} {what} "
            f"(position {np.round(x[i], 6).tolist()} m, velocity {np.round(v[i], 4).tolist()} "
            f"m/s, angular velocity {np.round(state.angular_velocity[i], 4).tolist()} "
            f"rad/s).{seen} Likely cause: {cause}.")

    # -- public ----------------------------------------------------------------------
    def step(self, state: DemState) -> None:
        """Advance ``state`` by one time step (in place)."""
        self._step(state, closing_pending=False)
        if self.integrator == "verlet":
            self._close(state)

    def _close(self, state: DemState) -> None:
        """The closing half kick of velocity Verlet: v(t) from v(t - dt/2)."""
        self._kick_drift(state, 0.5 * self.dt, 0.0)

    def _step(self, state: DemState, *, closing_pending: bool) -> None:
        """One step; with velocity Verlet it leaves out the closing half kick.

        ``closing_pending``: the previous step's closing half kick was left out too; it is
        applied now, in the same pass as this step's opening kick (the same bits as two
        passes, one pass over the particles fewer per step).
        """
        self._ensure_neighbors(state)
        dt = self.dt
        half_skin2 = (0.5 * self.skin) ** 2
        if self.integrator == "verlet":
            if not state.forces_current:
                self._forces(state, state.time)
            moved2 = self._kick_drift(state, 0.5 * dt, dt,
                                      dt_close=0.5 * dt if closing_pending else 0.0)
            if moved2 > half_skin2:
                self._rebuild(state)
            self._forces(state, state.time + dt)
        else:
            self._forces(state, state.time)
            moved2 = self._kick_drift(state, dt, dt)
            state.forces_current = False
            if moved2 > half_skin2:
                self._rebuild(state)
        state.step += 1
        state.time += dt

    def run(self, state: DemState, *, steps: int,
            callback: Callable[[DemState], None] | None = None, callback_every: int = 0,
            progress: bool = False, description: str = "DEM") -> DemState:
        """Advance ``state`` by ``steps`` time steps (in place) and return it.

        Parameters
        ----------
        state : DemState
            The state to advance.
        steps : int
            Number of steps, a whole number >= 0.
        callback : callable, optional
            Called as ``callback(state)`` every ``callback_every`` steps, with v(t). One
            with a true ``reads_only_mesh_loads`` attribute (as on the GPU) promises to
            read only ``state.time``, ``state.step`` and ``state.meshes.loads()``, and
            may see the velocities half a kick early.
        callback_every : int
            Steps between callbacks, >= 0 (0: never).
        progress : bool
            Show a progress bar with an ETA.
        description : str
            Label of the progress bar.
        """
        check_run_arguments(steps, callback_every)
        bar = None
        if progress:
            from tqdm import tqdm

            bar = tqdm(total=steps, desc=description, unit="step", mininterval=0.5)
        # velocity Verlet: each step's closing half kick rides on the next step's pass,
        # and is applied on its own only before a callback and at the end (so between
        # those the speed-limit check sees v(t + dt/2), not v(t)). A callback that reads
        # only the mesh loads (``reads_only_mesh_loads``, as the tiller's per-step
        # recorder) needs no v(t): the kick keeps riding, the same bits, one pass fewer.
        verlet = self.integrator == "verlet"
        light = bool(getattr(callback, "reads_only_mesh_loads", False))
        pending = False
        try:
            for k in range(steps):
                self._step(state, closing_pending=pending)
                pending = verlet
                if callback is not None and callback_every and (k + 1) % callback_every == 0:
                    if not light:
                        self._close(state)
                        pending = False
                    callback(state)
                if bar is not None and (k + 1) % 50 == 0:
                    bar.update(50)
            if pending:
                self._close(state)
        finally:
            if bar is not None:
                bar.update(steps - bar.n)
                bar.close()
        return state
