"""The compiled backend's simulator: a State marshalled into the kernel's arrays and back."""

from __future__ import annotations

import numpy as np

from ....model import laws
from ....model.params import Params
from ... import diagnostics, protocol
from ...state import DONE, State
from ...velocity import CG_MAX_ITER, solver_kind
from ..base import SimulatorBase
from .compiler import TrialPairs, _fit_attempts, numba
from .observables import _band_profile, _motion, _speed_in_hopper
from .records import (
    _OVERFLOW,
    N_OUT_F,
    N_OUT_I,
    O_H_NEXT,
    O_ITERS,
    O_JUMP,
    O_LAST_SPEED,
    O_NPAIRS,
    O_STATUS,
    O_STEPS,
    O_TIME,
    Spec,
    Tables,
)
from .stepping import _advance_batch, _advance_batch_serial

# ---------------------------------------------------------------------------------------------
# The simulator
# ---------------------------------------------------------------------------------------------


class NumbaSimulator(SimulatorBase):
    """The compiled backend (``"numba"``): the model of the reference, one compiled call per
    :meth:`advance` for the whole batch, trials in parallel.

    The first call compiles the kernels (cached on disk). ``numba.set_num_threads`` sets the
    number of threads the trials are spread over; results do not depend on it.
    """

    backend = "numba"

    def __init__(self, params: Params) -> None:
        super().__init__(params)
        self.placement_fit = _fit_attempts
        tab = self.tableau
        inter = params.interactions
        num = params.numerics
        kind = solver_kind(num.solver)
        # each wall segment's line: unit normal (nx, ny) and offset c, |n . x - c| its
        # distance; unit direction (ux, uy), offset u . a and length L, u . x - u . a the
        # position along it (beyond [0, L]: off its ends)
        d = self.walls.b - self.walls.a
        length = np.hypot(d[:, 0], d[:, 1])
        u = d / length[:, None]
        nrm = np.stack([-u[:, 1], u[:, 0]], axis=1)
        wn = np.ascontiguousarray(
            np.concatenate(
                [
                    nrm,
                    np.sum(nrm * self.walls.a, axis=1)[:, None],
                    u,
                    np.sum(u * self.walls.a, axis=1)[:, None],
                    length[:, None],
                ],
                axis=1,
            )
        )
        f = float
        self._spec = Spec(
            f0=f(inter.f0),
            b=f(inter.b),
            c=f(inter.c),
            a=f(inter.a),
            pressure=f(self.pressure),
            visc=f(inter.visc_range),
            clamp=f(inter.wall_clamp),
            atol=f(num.rtol * params.droplets.radius),
            err_exp=f(tab.error_exponent),
            safety=f(tab.safety),
            min_factor=f(tab.min_factor),
            max_factor=f(tab.max_factor),
            adaptive=bool(tab.adaptive),
            solver=int(kind.method),
            sweeps=int(kind.sweeps(num.sweeps)),
            cg_tol=f(num.cg_tol),
            cg_max_iter=int(CG_MAX_ITER),
            contact=int(laws.CONTACT_LAW_CODES[inter.contact_law]),
            linear_wall=laws.WALL_LAW_CODES[inter.wall_law] == laws.WALL_LAW_CODES["linear"],
            wall_attraction=bool(self.wall_attraction),
            channel_length=f(params.hopper.channel_length),
            cutoff=f(self.range + self.skin),
            skin=f(self.skin),
        )
        self._tables = Tables(
            ta=np.ascontiguousarray(tab.a_matrix, float),
            tb=np.ascontiguousarray(tab.b_array, float),
            te=np.ascontiguousarray(tab.e_array, float),
            wa=np.ascontiguousarray(self.walls.a, float),
            wb=np.ascontiguousarray(self.walls.b, float),
            wn=wn,
        )
        # numba types a plain tuple on its fast path (records.py): the kernel names them again
        self._kernel_spec = (tuple(self._spec), tuple(self._tables))

    def _new_pairs(self, state: State, cap: int | None = None) -> TrialPairs:
        n = state.n
        if cap is None:
            # a disc has at most 7 neighbours within the default cutoff (1.2 diameters) in 2D, so
            # 4 pairs per droplet hold any packing; a list that outgrows its room (a larger
            # skin) makes the call run again with twice the room, kept for later calls. The
            # lists are copied at every call: room to spare costs time.
            cap = max(1, min(n * (n - 1) // 2, 4 * n))
        return TrialPairs(
            i=np.zeros((state.k, cap), np.int32),
            j=np.zeros((state.k, cap), np.int32),
            count=np.full(state.k, -1, np.int64),
            ref_pos=state.pos.copy(),
        )

    def advance(self, state: State, n_steps: int, dt: float | None = None) -> State:
        """Integrate every trial by ``n_steps`` steps (see :meth:`NumpySimulator.advance`)."""
        h, h_trial = self.step_size(state, dt)
        n_steps = protocol.check_steps(n_steps)
        run = state.phase != DONE
        hvec = h_trial.copy()
        if self.tableau.adaptive and state.step_size is not None and dt is None:
            hvec = np.asarray(state.step_size, float).copy()
        pairs = state.pairs
        if not (
            isinstance(pairs, TrialPairs)
            and pairs.i.shape[0] == state.k
            and pairs.ref_pos.shape == state.pos.shape
        ):
            pairs = self._new_pairs(state)
        weight = state.g[:, None] * state.radius**3
        while True:
            pos = np.ascontiguousarray(state.pos, float).copy()
            vel = np.ascontiguousarray(state.vel, float).copy()
            alive = state.alive.copy()
            exited = state.exited.copy()
            exit_time = state.exit_time.copy()
            pi, pj = pairs.i.copy(), pairs.j.copy()
            ref = pairs.ref_pos.copy()
            path = np.zeros(state.alive.shape)
            out_f = np.zeros((state.k, N_OUT_F))
            out_i = np.zeros((state.k, N_OUT_I), np.int64)
            threads = numba.get_num_threads()
            parallel = state.k > 1 and threads > 1
            kernel = _advance_batch if parallel else _advance_batch_serial
            # the trials go out in chunks of about a quarter of a thread's share, each to the next
            # thread that comes free (instead of one fixed share per thread): a thread that
            # wakes late, as after the caller's own work between two env steps, then takes fewer
            # trials. Measured on the env's vector scene with work between the steps: 7 % more
            # steps per second. The results do not depend on it (each trial is integrated alone).
            prev_chunk = numba.set_parallel_chunksize(max(1, state.k // (4 * threads)))
            try:
                # the fields of records.Trials, Lists and Out, in order, as plain tuples
                # (records.py says why)
                trials = (
                    pos,
                    vel,
                    np.ascontiguousarray(state.radius, float),
                    alive,
                    exited,
                    exit_time,
                    weight,
                    path,
                    np.ascontiguousarray(state.floor, bool),
                    np.ascontiguousarray(run, bool),
                    hvec,
                    state.time.astype(float),
                    state.steps.astype(np.int64),
                )
                lists = (pi, pj, pairs.count, ref)
                out = (out_f, out_i)
                kernel(*self._kernel_spec, trials, lists, out, int(n_steps))
            finally:
                numba.set_parallel_chunksize(prev_chunk)
            if not (out_i[:, O_STATUS] == _OVERFLOW).any():
                break
            # a trial's list outgrew its capacity: redo the call with twice the room
            pairs = self._new_pairs(state, 2 * pairs.i.shape[1])
        self.solve_iterations += int(out_i[:, O_ITERS].sum())
        motion = np.empty((state.k, 6))
        _motion(
            np.ascontiguousarray(state.pos, float),
            np.ascontiguousarray(state.vel, float),
            np.ascontiguousarray(state.alive, bool),
            pos,
            vel,
            alive,
            path,
            motion,
        )
        diagnostics.check_finite(
            self, pos, vel, float(h_trial.max(initial=h)), vmax=float(motion[:, 5].max())
        )
        step_size = None
        if self.tableau.adaptive:
            prev = state.step_size if state.step_size is not None else np.full(state.k, h)
            step_size = np.where(run, out_f[:, O_H_NEXT], prev)
        new = state.replace(
            pos=pos,
            vel=vel,
            alive=alive,
            exited=exited,
            exit_time=exit_time,
            time=out_f[:, O_TIME].copy(),
            steps=out_i[:, O_STEPS].copy(),
            pairs=TrialPairs(i=pi, j=pj, count=out_i[:, O_NPAIRS].copy(), ref_pos=ref),
            step_size=step_size,
        )
        return diagnostics.check_chatter(
            self,
            state,
            new,
            path,
            out_f[:, O_LAST_SPEED].copy(),
            out_f[:, O_JUMP].copy(),
            int(n_steps),
            h_trial,
            motion=tuple(motion[:, c].copy() for c in range(5)),
        )

    def band_profile(
        self, state: State, edges: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:func:`cohesive_hopper.engine.state.band_profile`, compiled (the same sums, in the same
        order)."""
        nb = len(edges) - 1
        count = np.zeros((state.k, nb), np.int64)
        area = np.zeros((state.k, nb))
        vy = np.zeros((state.k, nb))
        _band_profile(
            np.ascontiguousarray(state.pos, float),
            np.ascontiguousarray(state.vel, float),
            np.ascontiguousarray(state.radius, float),
            np.ascontiguousarray(state.alive, bool),
            np.ascontiguousarray(edges, float),
            count,
            area,
            vy,
        )
        return count, area, vy

    def max_speed_in_hopper(self, state: State) -> np.ndarray:
        """:func:`cohesive_hopper.engine.protocol.max_speed_in_hopper`, compiled."""
        out = np.empty(state.k)
        _speed_in_hopper(
            np.ascontiguousarray(state.pos, float),
            np.ascontiguousarray(state.vel, float),
            np.ascontiguousarray(state.alive, bool),
            out,
        )
        return out
