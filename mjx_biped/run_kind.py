"""Which run a config asks for, chosen once: one training run (:class:`mjx_biped.training.Trainer`) or a
population of seeds whose best is kept (:class:`mjx_biped.population.PopulationRun`). ``train.py`` and
:func:`train` both start runs here, so the library and the command follow the same rules."""

from __future__ import annotations

from pathlib import Path

from mjx_biped.config import Config, ConfigError


def make_run(cfg: Config, output: str | Path | None, resume: bool = False, verbose: bool = True,
             init_from: str | Path | None = None, export: bool = True, lock=None, in_job: bool = False):  # fmt: skip
    """The run object (``.run()`` -> TrainResult) for ``cfg``; ``lock``: the run directory's, taken by the caller;
    ``in_job``: this process is one of a multi-process job."""
    kw = dict(resume=resume, verbose=verbose, init_from=init_from, export=export, lock=lock)
    if cfg.population.members == 1:
        from mjx_biped.training import Trainer

        return Trainer(cfg, output, **kw)
    if in_job:
        raise ConfigError("population.members", "a population trains in one process: run it without --coordinator")
    from mjx_biped.population import PopulationRun

    return PopulationRun(cfg, Path(output) if output is not None else None, **kw)


def train(config: Config, output: str | Path | None = None, resume: bool = False, verbose: bool = True,
          init_from: str | Path | None = None, export: bool = True):  # fmt: skip
    """Train ``config``, as ``train.py`` does: one run, or a population (``population.members`` > 1).

    With ``output``, a new run needs a directory that holds no other run, and the run writes
    checkpoints, logs, plots, summary.json and (``export``) policy.npz there.
    """
    return make_run(config, output, resume=resume, verbose=verbose, init_from=init_from, export=export).run()
