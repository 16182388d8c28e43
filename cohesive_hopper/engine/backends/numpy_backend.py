"""The reference backend: the model in plain NumPy, batched over independent trials.

:class:`NumpySimulator` evaluates the laws of :mod:`cohesive_hopper.model.laws` on whole pair lists
at once (:meth:`~cohesive_hopper.engine.backends.base.SimulatorBase.forces`), solves the overdamped
velocities (:mod:`cohesive_hopper.engine.velocity`) and steps with its integrator, an object of
:mod:`cohesive_hopper.engine.integrators` built from the tableau; what each step decides (exits,
removals, the jump check) is :mod:`cohesive_hopper.engine.events`. Every trial of a batch evolves
as if it were alone: pair lists never mix trials, a trial's forces are summed in a fixed order,
the velocity solve stops on each trial's own residual, so k trials in one batch equal the same
trials run one by one, bit for bit.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .. import diagnostics, events, neighbors, protocol
from ..state import DONE, State
from .base import SimulatorBase


class NumpySimulator(SimulatorBase):
    """The reference (NumPy) engine for one :class:`~cohesive_hopper.model.params.Params`.

    Choices (solver, integrator, wall law) are bound when the simulator is built; the step only
    runs them. Use :meth:`init` for a new batch, :meth:`advance` to integrate, and
    :func:`cohesive_hopper.engine.runner.run_trials` for the whole protocol.
    """

    backend = "numpy"
    #: the droplet axis may shrink between calls (see
    #: :func:`~cohesive_hopper.engine.state.drop_removed`)
    drops_removed = True

    def advance(self, state: State, n_steps: int, dt: float | None = None) -> State:
        """Integrate every trial of ``state`` by ``n_steps`` steps of ``dt`` (default params.dt).

        Trials whose phase is DONE are carried along unchanged. Exits and removals are recorded
        after every step. Raises :class:`NumericalInstabilityError` if positions or velocities
        become non-finite or run away.

        With an adaptive integrator (``bs32``) each of the ``n_steps`` is one *attempted* step
        per trial (counted in ``steps``); a rejected attempt leaves the trial where it was and
        shrinks its step. The first step is ``dt`` (default params.dt), later ones follow each
        trial's error control (``state.step_size``).
        """
        h, h_trial = self.step_size(state, dt)
        n_steps = protocol.check_steps(n_steps)
        L = self.params.hopper.channel_length
        run = state.phase != DONE
        hvec = np.where(run, h_trial, 0.0)
        if self.tableau.adaptive and state.step_size is not None and dt is None:
            hvec = np.where(run, state.step_size, 0.0)
        pos, vel = state.pos, state.vel
        alive, exited = state.alive.copy(), state.exited.copy()
        exit_time, t = state.exit_time.copy(), state.time.copy()
        steps = state.steps.copy()
        path = np.zeros(alive.shape)
        last_speed = np.zeros(state.k)
        max_step = np.zeros(state.k)
        pairs = self.pair_list(state)
        cur = dataclasses.replace(state, alive=alive)
        open_ = (~state.floor & run)[:, None]  # the exit is open in the running trials

        def field_fn(x: np.ndarray, vg: np.ndarray) -> np.ndarray:
            # reads `cur` and `pairs` as they are when called (both change on removals/rebuilds)
            return self.velocity(x, vg, cur, pairs)

        for _ in range(n_steps):
            if pairs.needs_rebuild(pos, alive):
                pairs = neighbors.build(pos, alive, self.range, self.skin)
            new_pos, vel, h_used, hvec = self.integrator.step(pos, vel, hvec, field_fn, alive)
            new_pos = np.where(alive[..., None], new_pos, pos)
            d = new_pos - pos
            jumps = events.coordinate_change(d[..., 0], d[..., 1]).max(axis=1, initial=0.0)
            jumped = events.jumped(jumps, self.max_jump)
            if jumped.any():
                bad = int(np.argmax(jumped))
                diagnostics.raise_unstable(
                    self,
                    f"a droplet of trial {bad} moved {jumps[bad]:.3g} R in one step",
                    float(h_trial[bad]),
                    state,
                    bad,
                )
            step_len = events.norm(d[..., 0], d[..., 1])
            path += step_len
            max_step = np.maximum(max_step, jumps)
            last_speed = step_len.max(axis=1, initial=0.0) / np.where(h_used > 0, h_used, np.inf)
            # discharge: first crossing of y = 0 with the exit open, time interpolated
            y0, y1 = pos[..., 1], new_pos[..., 1]
            exited, exit_time = events.record_exits(
                exited, exit_time, alive, open_, t[:, None], y0, y1, h_used[:, None]
            )
            gone = events.removed(alive, y1, L)
            pos = new_pos
            t = t + h_used
            steps = steps + run
            if gone.any():
                alive = alive & ~gone
                vel = np.where(alive[..., None], vel, 0.0)
                cur = dataclasses.replace(state, alive=alive)
                pairs = neighbors.build(pos, alive, self.range, self.skin)
        diagnostics.check_finite(self, pos, vel, float(h_trial.max(initial=h)))
        step_size = np.where(run, hvec, state.step_size if state.step_size is not None else h)
        new = dataclasses.replace(
            state,
            pos=pos,
            vel=vel,
            alive=alive,
            exited=exited,
            exit_time=exit_time,
            time=t,
            steps=steps,
            pairs=pairs,
            step_size=step_size if self.tableau.adaptive else None,
        )
        return diagnostics.check_chatter(
            self, state, new, path, last_speed, max_step, n_steps, h_trial
        )
