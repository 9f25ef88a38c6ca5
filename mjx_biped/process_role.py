"""What this process does in its training run, chosen once (:func:`of_this_process`).

A plain run's one process does everything: it locks, reads and writes the run directory, prints, and
may drop a call in progress when stopped. In a multi-process job (:mod:`mjx_biped.distributed`) every
process steps its own envs; they run calls of one size, finish every call together and agree after each
on a stop, and all start from process 0's state; process 0 alone touches the run directory and prints.
The trainer asks its role, never the process index.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

from mjx_biped import distributed, run_dir, run_lock
from mjx_biped.call_size import CallSizer
from mjx_biped.checkpoint import CheckpointError
from mjx_biped.config import Config, ConfigError


class Alone:
    """The only process of a plain run."""

    processes = 1
    drop_calls = True  # a stop may leave a call running: nobody waits on it
    prints = True

    def run_config(self, cfg: Config, output: Path | None, resume: bool) -> Config:
        """The config the run trains: a resume's own (its directory's, ``cfg``'s overrides checked against it); a
        new run's ``cfg``, its directory checked to hold no other run."""
        if resume:
            if output is None:
                raise ConfigError("", "--resume needs the run directory")
            return run_dir.resume_config(output, cfg)
        if output is not None:
            run_dir.check_new_run_dir(output)
        return cfg

    def lock(self, output: Path | None, resume: bool, held: run_lock.RunLock | None) -> run_lock.RunLock | None:
        """``output`` locked for this run (``held``: the lock the caller took already)."""
        if output is None or held is not None:
            return held
        return run_lock.acquire(output, "--resume" if resume else "--output")

    def recheck(self, output: Path | None, resume: bool) -> None:
        """Under the lock, a new run's directory checked again: a run may have ended there meanwhile."""
        if output is not None and not resume:
            run_dir.check_new_run_dir(output)

    def run_dir(self, output: Path | None) -> Path | None:
        """Where this process writes (None: nowhere)."""
        return output

    def starting(self, load: Callable, ts, where: dict):
        """(state, where it stands) the run starts from: ``load(ts, where)``'s (fresh, warm-started, restored)."""
        return load(ts, where)

    def takes_stop(self, writes: bool) -> bool:
        """Whether SIGTERM stops the run with a checkpoint: where it writes one (``writes``) or is a job's."""
        return writes

    def stopped_elsewhere(self, stopped_here: bool) -> bool:
        """Whether another process asked for a stop (every process of a job calls this after each call)."""
        return False

    def sizer(self, most: int, seconds: float, fixed: bool) -> CallSizer:
        """How many iterations each call runs: by time (``seconds``) unless the config fixes it."""
        return CallSizer.fixed(most) if fixed else CallSizer(most, seconds)

    def envs(self, per_process: int) -> int:
        """The run's envs: every process's."""
        return per_process * self.processes

    def describe(self) -> str:
        """Words for the run's first line after "N envs on D x device"."""
        return ""


class JobLead(Alone):
    """Process 0 of a job: the run directory's and the printing's, and the job's agreements.

    Each step where process 0 may refuse the run (its config against the checkpoint, the directory, the state
    to load) ends in an agreement (:meth:`_agreed`): the others would otherwise wait for it in a collective it
    never joins, and the job would end only at the runtime's shutdown barrier, 300 s later, with a C++ trace."""

    drop_calls = False  # the others would wait on a call it dropped

    def __init__(self, processes: int):
        self.processes = processes

    def _agreed(self, work: Callable):
        """``work()``'s result; its ConfigError or CheckpointError told to every process, then raised."""
        try:
            got = work()
        except (ConfigError, CheckpointError) as e:
            _said(str(e))
            raise
        _said(None)
        return got

    def run_config(self, cfg: Config, output: Path | None, resume: bool) -> Config:
        return self._agreed(lambda: Alone.run_config(self, cfg, output, resume))

    def recheck(self, output: Path | None, resume: bool) -> None:
        self._agreed(lambda: Alone.recheck(self, output, resume))

    def starting(self, load: Callable, ts, where: dict):
        return distributed.from_writer(*self._agreed(lambda: load(ts, where)))

    def takes_stop(self, writes: bool) -> bool:
        return True  # every process takes SIGTERM as a stop of the job (they agree after each call)

    def stopped_elsewhere(self, stopped_here: bool) -> bool:
        return distributed.any_process(stopped_here) and not stopped_here

    def sizer(self, most: int, seconds: float, fixed: bool) -> CallSizer:
        return CallSizer.fixed(most)  # every process must run the same count

    def describe(self) -> str:
        return f" in each of {self.processes} processes"


class JobMember(JobLead):
    """Another process of a job: it steps its envs and agrees; it never touches the run directory (train.py
    gave it process 0's config) nor prints."""

    prints = False

    def _agreed(self, work: Callable):
        """``work()``'s result (this process's part of the step), or process 0's refusal of the step raised here."""
        got = work()
        refusal = _said(None)
        if refusal:
            raise ConfigError("", f"process 0 stopped: {refusal}")
        return got

    def run_config(self, cfg: Config, output: Path | None, resume: bool) -> Config:
        return self._agreed(lambda: cfg)

    def lock(self, output: Path | None, resume: bool, held: run_lock.RunLock | None) -> run_lock.RunLock | None:
        return None

    def recheck(self, output: Path | None, resume: bool) -> None:
        self._agreed(lambda: None)

    def run_dir(self, output: Path | None) -> Path | None:
        return None

    def starting(self, load: Callable, ts, where: dict):
        return distributed.from_writer(*self._agreed(lambda: (ts, where)))  # replaced by process 0's


def _said(text: str | None) -> str | None:
    """Process 0's ``text`` on every process (a job's collective: every process calls it at the same point)."""
    return json.loads(distributed.share(json.dumps(text)))


def of_this_process() -> Alone:
    """This process's role, from JAX's process index and count."""
    import jax

    if jax.process_count() == 1:
        return Alone()
    return JobLead(jax.process_count()) if jax.process_index() == 0 else JobMember(jax.process_count())
