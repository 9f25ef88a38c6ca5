"""``python train.py``: the training command line (a thin layer over :mod:`mjx_biped.training`)."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from mjx_biped.cli_common import OneLineParser, closed_stdout_ends_quietly, whole_count
from mjx_biped.config import ConfigError, check_trainable, load_config

EPILOG = """inputs:
  --config NAME|FILE   a config in configs/ (paper, navigate, smoke, random_relative) or a YAML file
  --output DIR         a new run's directory (default runs/CONFIG); one that holds a run needs --resume
  --resume DIR         a run directory (config.yaml, checkpoints/); a resume may change train.* and the
                       simulator (env.sim.impl, env.sim.threads) only; one process writes a run at a time
  --init-from DIR      another run's directory or checkpoints/ with the same observation and action sizes
  --num-envs N         N >= 1, a multiple of the device count, dividing ppo.batch_size * ppo.num_minibatches
  --num-timesteps N    N >= 0 env steps, rounded up to whole PPO iterations (the run says so)
  --seed S             S >= 0
  --set KEY=VALUE      any config field, VALUE in YAML syntax; a bad one stops with one line naming it

examples:
  python train.py --config smoke                    # CPU: a minute through the whole pipeline
  python train.py --num-envs 2048                   # GPU: the paper from scratch, 96 M env steps
  python train.py --config navigate                 # GPU: the whole task, from scratch, 400 M env steps
  python train.py --num-envs 4096 --set ppo.learning_rate=1e-4 --set env.obs_mode=relative
  python train.py --resume runs/paper               # continue a killed run
  python train.py --config paper --set env.scenario.paper_jitter=0.3 --init-from runs/paper --output runs/paperj
                                                    # fine-tune a trained policy on a changed task

Any config field can be overridden with --set SECTION.FIELD=VALUE (YAML syntax
for the value, e.g. env.sim.kp=[200,200,200,250,80,80]).

environment:
  MJX_BIPED_COMPILE_CACHE=DIR|off   compiled programs kept for the next start (default ~/.cache/mjx_biped/jax)"""


def build_parser() -> argparse.ArgumentParser:
    p = OneLineParser(
        prog=Path(sys.argv[0]).name if sys.argv and sys.argv[0] else "train.py",
        description="Train the JVRC-1 obstacle-walking policy with Brax PPO on MJX.",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--config", default="paper", help="config name in configs/ or a YAML path (default: paper)")
    p.add_argument("--num-envs", type=int, help="parallel environments (train.num_envs)")
    p.add_argument("--num-timesteps", type=whole_count, help="total env steps (train.num_timesteps)")
    p.add_argument("--seed", type=int, help="random seed (train.seed)")
    p.add_argument("--output", type=Path, help="run directory for checkpoints, logs and plots (default: runs/CONFIG)")
    p.add_argument("--resume", type=Path, metavar="DIR", help="continue the run in DIR from its latest checkpoint")
    p.add_argument("--init-from", type=Path, metavar="DIR",
                   help="start a new run from DIR's latest checkpoint (networks, normaliser, optimizer)")  # fmt: skip
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a config field")
    p.add_argument("--no-export", action="store_true", help="do not export policy.npz at the end")
    g = p.add_argument_group("multi-host (jax.distributed); num_envs is per host")
    g.add_argument("--coordinator", metavar="HOST:PORT", help="address of process 0 (jax.distributed.initialize)")
    g.add_argument("--num-processes", type=int, help="number of processes (hosts) in the job")
    g.add_argument("--process-id", type=int, help="this process's index, 0 .. num_processes-1")
    g.add_argument("--join-timeout", type=int, default=120, metavar="S",
                   help="seconds to wait for the coordinator and the other processes (default 120)")  # fmt: skip
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    return p


def _cli_overrides(args) -> list:
    ov = list(args.set)
    for flag, key in (("num_envs", "train.num_envs"), ("num_timesteps", "train.num_timesteps"), ("seed", "train.seed")):
        value = getattr(args, flag)
        if value is not None:
            ov.append((key, value))
    return ov


def _load(args) -> tuple:
    """(config, run directory, resume?, lock) from the flags: the config checked for training, the run locked."""
    if args.resume is not None:
        run_dir = args.resume
        saved = run_dir / "config.yaml"
        if not saved.exists():
            raise ConfigError("--resume", f"{run_dir} is not a run directory (no config.yaml)")
        cfg = load_config(saved, _cli_overrides(args))
        output, resume = run_dir, True
    else:
        cfg = load_config(args.config, _cli_overrides(args))
        output, resume = args.output or Path("runs") / cfg.name, False
    check_trainable(cfg)
    from mjx_biped import run_lock  # no JAX: the lock comes before it is imported

    return cfg, output, resume, run_lock.for_run(output, resume)


def _join(args) -> bool:
    """A multi-process job joined (JAX imported for it: the lock then comes after); False for a plain run."""
    from mjx_biped import distributed

    distributed.check_args(args.coordinator, args.num_processes, args.process_id)
    if args.coordinator is None:
        return False
    distributed.initialize(args.coordinator, args.num_processes, args.process_id, args.join_timeout)
    return True


def _start(args) -> tuple:
    """(config, output, resume?, lock, init_from, where the job's files go) for this process. In a job, process 0
    loads and locks and the others take its config (they neither read nor write a run directory, output None);
    one's error stops every process."""
    from mjx_biped import distributed

    if not _join(args):
        cfg, output, resume, lock = _load(args)
        return cfg, output, resume, lock, args.init_from, str(output)
    import json

    import yaml

    from mjx_biped.config import config_from_dict, dump_config

    got = None
    if args.process_id == 0:
        try:
            cfg, output, resume, lock = _load(args)
            got = {"config": dump_config(cfg), "resume": resume, "output": str(output)}
        except ConfigError as e:
            got = {"error": str(e)}
    got = json.loads(distributed.share(json.dumps(got)))
    if "error" in got:
        raise ConfigError("", got["error"] if args.process_id == 0 else f"process 0 stopped: {got['error']}")
    if args.process_id == 0:
        return cfg, output, resume, lock, args.init_from, str(output)
    where = f"{got['output']} (written by process 0, on its host)"
    return config_from_dict(yaml.safe_load(got["config"])), None, got["resume"], None, None, where


@closed_stdout_ends_quietly
def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    from mjx_biped import distributed
    from mjx_biped.distributed import DistributedError

    try:
        cfg, output, resume, lock, init_from, where_out = _start(args)
    except (ConfigError, DistributedError) as e:
        print(f"error: {e}", file=sys.stderr)
        distributed.leave()
        return 2

    if args.coordinator is None:  # a job's processes keep one CPU device each
        from mjx_biped import cpu_devices

        cpu_devices.apply(cfg.train.cpu_devices)
    from mjx_biped import compile_cache

    _, where = compile_cache.enable()  # before the first compile: a resume or a rerun loads its programs
    if not args.quiet:
        print(where)
    from mjx_biped.checkpoint import CheckpointError
    from mjx_biped.run_kind import make_run

    try:
        result = make_run(cfg, output, resume=resume, verbose=not args.quiet, init_from=init_from,
                          export=not args.no_export, lock=lock, in_job=args.coordinator is not None).run()  # fmt: skip
    except (ConfigError, CheckpointError) as e:
        print(f"error: {e}", file=sys.stderr)
        distributed.leave()
        return 2
    except OSError as e:  # a full disk, a directory gone: what was written before stays whole (atomic.py)
        print(f"error: could not write the run's files: {e}", file=sys.stderr)
        sys.stderr.flush()
        os._exit(2)  # orbax's and XLA's threads would print over the one line at a normal exit
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except Exception as e:  # noqa: BLE001 - in a job: a collective whose peer died (XLA's runtime errors)
        if args.coordinator is None:
            raise
        first = (str(e).strip().splitlines() or [type(e).__name__])[0][:300]
        print(f"error: {distributed.lost(first)}", file=sys.stderr, flush=True)
        os._exit(3)  # the runtime's shutdown barrier would wait for the dead process, then abort with a trace
    how = f"stopped ({result.stopped})" if result.stopped else "done"
    each = f"{result.members} members x " if result.members > 1 else ""
    print(f"{how}: {each}{result.env_steps:,} env steps in {result.wall_time_s:.1f} s "
          f"(first step after {result.time_to_first_step_s:.1f} s); outputs in {where_out}")  # fmt: skip
    code = 130 if result.stopped == "interrupted" else 0
    distributed.leave()
    if result.stopped:
        # every output is written; a normal exit would wait in XLA's teardown for a dropped call to end
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    return code


if __name__ == "__main__":
    sys.exit(main())
