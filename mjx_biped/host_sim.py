"""C MuJoCo stepping a batch of envs on the host's cores (``env.sim.impl: c``).

One call steps ``N`` envs one control step (``substeps`` ``mj_step`` calls each) with
``mujoco.rollout``'s persistent thread pool, from states and controls given as arrays, and returns
the new states and the env's reads (:mod:`mjx_biped.readout`). Nothing of an env lives here between
calls: the state is the caller's (the env's pytree), so the env stays a pure function. What is kept
is a cache: the per-env models of a batch whose envs run under their own physics (perturbed masses,
gains, ...; obstacle sizes that take part in contacts), rewritten only where an env's values changed.

Why ``mujoco.rollout`` and not a Python loop over ``MjData``: on 2 cores it stepped the paper model
at 11.3 k control steps/s (256 envs) against 7.2 k for two Python threads, whose per-env copies hold
the GIL. Its one limit: it takes ``qacc_warmstart`` but does not return it, so the solver's warm start
of a control step is the last substep's change of velocity over the time step (the acceleration the
velocity update used). With the config's Newton solver the states still equal an ``mj_step`` loop's
to float32 rounding (tests/test_host_sim.py).

NumPy and MuJoCo only (no JAX): importable by the plain-MuJoCo rollout.
"""

from __future__ import annotations

import contextlib
import copy
import functools
import hashlib
import os
import threading
from collections import Counter

import mujoco
import numpy as np
from mujoco import rollout as mj_rollout

from mjx_biped import readout

STATE = mujoco.mjtState


@contextlib.contextmanager
def collected_warnings():
    """Within the block C MuJoCo's warnings (printed to stdout by default, one per solver call while a
    simulation diverges) go to the yielded :class:`collections.Counter` instead; the previous handler
    comes back after it."""
    seen: Counter = Counter()
    previous = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(lambda msg: seen.update([msg]))
    try:
        yield seen
    finally:
        mujoco.set_mju_user_warning(previous)


def all_cores() -> int:
    """The cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


class HostBatch:
    """Steps batches of envs of one model in C MuJoCo (see the module's doc)."""

    def __init__(self, model: mujoco.MjModel, info, substeps: int, threads: int = 0, push: bool = False):
        """``model``: built with ``readouts=True``; ``threads``: 0 for all cores; ``push``: the control
        carries ``xfrc_applied`` (a push on the base), as ``env.perturb.push_on`` asks."""
        self.model, self.info, self.substeps = model, info, substeps
        self.threads = threads or all_cores()
        self.layout = readout.SensorLayout.of(model, info)
        full = mujoco.mj_stateSize(model, STATE.mjSTATE_FULLPHYSICS)
        if full != 1 + model.nq + model.nv + model.na:
            raise ValueError(f"impl=c steps models whose physics state is time, qpos, qvel, act; this one has "
                             f"{full} values (plugins or history)")  # fmt: skip
        self.control_spec = STATE.mjSTATE_CTRL | STATE.mjSTATE_MOCAP_POS | (STATE.mjSTATE_XFRC_APPLIED if push else 0)
        self.push = push
        # one thread: the calling one (no pool to hand the work to)
        self._pool = mj_rollout.Rollout(nthread=0 if self.threads == 1 else self.threads)
        self._datas = [mujoco.MjData(model) for _ in range(self.threads)]
        self._lock = threading.Lock()  # one batch at a time (several devices may call at once)
        self._models: list[mujoco.MjModel] = []  # per-env models, when fields are given
        self._written: dict[str, np.ndarray] = {}  # the field values each of them holds
        self.warnings: Counter = Counter()  # C MuJoCo's, of steps no caller collected them for

    @functools.cached_property
    def key(self) -> str:
        """What this batch steps, in 16 hex digits: the same for the same model (its binary form), substeps,
        threads and push in any process; a compiled program that calls it is named by it (impl=c's cache)."""
        buf = np.empty(mujoco.mj_sizeModel(self.model), np.uint8)
        mujoco.mj_saveModel(self.model, None, buf)
        what = f"{self.substeps}:{self.threads}:{int(self.push)}:".encode()
        return hashlib.sha256(what + buf.tobytes()).hexdigest()[:16]

    def step(self, qpos, qvel, warmstart, ctrl, mocap_pos, xfrc_applied, fields: dict) -> tuple:
        """One control step of every env: arrays with any leading batch shape ``(...)``.

        ``fields``: model fields per env (``(..., *shape)`` each, e.g. ``body_mass``) or empty for the
        nominal model. Returns ``(qpos, qvel, qacc, readout)`` with the same leading shape (float64).
        """
        lead = np.shape(qpos)[:-1]
        n = int(np.prod(lead, dtype=int))
        flat = lambda x, w: np.ascontiguousarray(np.reshape(x, (n, w)), dtype=np.float64)  # noqa: E731
        m = self.model
        state0 = np.concatenate([np.zeros((n, 1)), flat(qpos, m.nq), flat(qvel, m.nv), np.zeros((n, m.na))], axis=1)
        # the control, in mjtState's order: ctrl, xfrc_applied, mocap_pos
        parts = [flat(ctrl, m.nu)] + ([flat(xfrc_applied, 6 * m.nbody)] if self.push else [])
        control = np.concatenate(parts + [flat(mocap_pos, 3 * m.nmocap)], axis=1)
        control = np.repeat(control[:, None, :], self.substeps, axis=1)  # held through the substeps
        with self._lock:
            models = self._models_for(n, {k: np.reshape(v, (n, *np.shape(v)[len(lead) :])) for k, v in fields.items()})
            state = np.empty((n, self.substeps, state0.shape[1]))
            sensordata = np.empty((n, self.substeps, m.nsensordata))
            # a caller's handler (the rollout's, per episode) takes them; else they are counted here, not printed
            own = collected_warnings() if mujoco.get_mju_user_warning() is None else contextlib.nullcontext()
            with own as seen:
                self._pool.rollout(models, self._datas, state0, control, control_spec=self.control_spec,
                                   nstep=self.substeps, initial_warmstart=flat(warmstart, m.nv), state=state,
                                   sensordata=sensordata, skip_checks=True)  # fmt: skip
            if seen:
                self.warnings.update(seen)
        q, v = slice(1, 1 + m.nq), slice(1 + m.nq, 1 + m.nq + m.nv)
        # rollout stops an env at its first warning (a diverging state, autoreset being off) and repeats that
        # state to the end: its clock stopped short. It diverged: NaN, as MJX's and mj_step's would be
        stopped = state[:, -1, 0] < (self.substeps - 0.5) * m.opt.timestep
        state[stopped, :, 1:] = np.nan
        qpos1, qvel1 = state[:, -1, q], state[:, -1, v]
        before = state[:, -2, v] if self.substeps > 1 else state0[:, v]
        qacc = (qvel1 - before) / m.opt.timestep
        reads = readout.of_sensordata(sensordata[:, -1], self.layout)
        shaped = lambda x: np.reshape(x, lead + np.shape(x)[1:])  # noqa: E731
        return shaped(qpos1), shaped(qvel1), shaped(qacc), readout.Readout(*(shaped(x) for x in reads))

    def _models_for(self, n: int, fields: dict) -> list[mujoco.MjModel]:
        """The model of each env: the nominal one, or per-env copies holding ``fields``."""
        if not fields:
            return [self.model] * n
        while len(self._models) < n:
            self._models.append(copy.copy(self.model))
        for k, v in fields.items():
            held = self._written.get(k)
            if held is None or held.shape[0] < n:
                held = np.full((max(n, len(self._models)), *v.shape[1:]), np.nan)
                self._written[k] = held
            changed = np.flatnonzero(np.any((held[:n] != v).reshape(n, -1), axis=1))
            for i in changed:  # an env's fields change at its reset only: few per step
                getattr(self._models[i], k)[:] = v[i]
            held[changed] = v[changed]
        return self._models[:n]
