"""Where one PPO iteration's time goes: physics, the rest of the env step, policy inference, the PPO update, the
symmetry loss, evaluation and what is left (the loop, the episode sums), per num_envs, on this machine's devices.

    python benchmarks/train_breakdown.py --config paper --num-envs 2048 8192 32768 --plot breakdown.png
    python benchmarks/train_breakdown.py --config smoke --num-envs 64 --repeats 2      # a CPU: a minute

Each stage is its own compiled program over the same devices (shard_map, as training runs), timed as the median
of ``--repeats`` calls after a compile, all in milliseconds per iteration (``unrolls x unroll_length`` control
steps of every env, the trainer's own layout):

- ``physics``: the env's physics call alone (``env.physics_step``, random actions, no rewards, no auto-reset);
- ``env rest``: the training env's step (rewards, observation, auto-reset, statistics) minus the physics;
- ``inference``: the iteration's unrolls with the policy (Brax's ``generate_unroll``) minus the env alone;
- ``update``: the learner without the symmetry loss; ``symmetry``: what the config's symmetry loss adds;
- ``eval``: one evaluation (``train.eval_episodes`` MJX episodes) spread over the iterations between two;
- ``other``: the whole iteration minus its unrolls and its update.

Appends a table to benchmarks/RESULTS.md; ``--plot`` draws the stacked bars.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import append_results, markdown_table  # noqa: E402
from train_scaling import sized  # noqa: E402

STAGES = ("physics", "env rest", "inference", "update", "symmetry", "eval", "other")


def timed(fn, args, repeats: int, out_of=lambda out: out) -> float:
    """Median seconds of ``fn(*args)`` over ``repeats`` calls, after one call that compiles."""
    import jax

    jax.block_until_ready(out_of(fn(*args)))
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(out_of(fn(*args)))
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


class Setup:
    """The trainer's parts for one config: env batch, networks, layout, a training state and envs on the mesh."""

    def __init__(self, cfg):
        import jax
        from jax.sharding import Mesh, NamedSharding
        from jax.sharding import PartitionSpec as P

        from mjx_biped import ppo_iteration, symmetry
        from mjx_biped.brax_adapter import TrainingWrapper
        from mjx_biped.env import BipedEnv
        from mjx_biped.training import Layout

        self.cfg, ndev = cfg, jax.local_device_count()
        self.layout = Layout.of(cfg, ndev)
        self.mesh = Mesh(np.array(jax.devices()), (ppo_iteration.AXIS,))
        self.rep, self.shard = P(), P(ppo_iteration.AXIS)
        self.env = BipedEnv(cfg.env, max_worlds=max(self.layout.envs_per_device, cfg.train.eval_episodes))
        self.wrapper = TrainingWrapper(self.env, stagger=cfg.train.stagger_episodes)
        obs, act = self.env.observation_size, self.env.action_size
        self.networks = ppo_iteration.make_networks(cfg, obs, act)
        self.optimizer = ppo_iteration.make_optimizer(cfg)
        self.maps = symmetry.Maps(cfg.env.obs_mode, self.env.model_info.num_obstacles, act)
        self.ts = jax.device_put(ppo_iteration.init_train_state(cfg, self.networks, obs, self.optimizer,
                                                                jax.random.PRNGKey(0)),
                                 NamedSharding(self.mesh, self.rep))  # fmt: skip
        keys = jax.random.split(jax.random.PRNGKey(1), cfg.train.num_envs)
        reset = self.on_mesh(self.wrapper.reset, (self.shard,), self.shard)
        self.envs = reset(jax.device_put(keys, NamedSharding(self.mesh, self.shard)))
        self.steps = self.layout.unrolls * cfg.ppo.unroll_length  # control steps of every env per iteration

    def on_mesh(self, fn, in_specs, out_specs):
        import jax

        return jax.jit(jax.shard_map(fn, mesh=self.mesh, in_specs=in_specs, out_specs=out_specs, check_vma=False))


def _random_steps(step, steps: int):
    """``run(state, key)``: ``steps`` calls of ``step(state, random actions)``."""
    import jax

    from mjx_biped.ppo_iteration import AXIS

    def run(state, key):
        n = state.obs.shape[0]
        body = lambda s, k: (step(s, jax.random.uniform(k, (n, 12), minval=-1.0, maxval=1.0)), ())  # noqa: E731
        keys = jax.random.split(jax.random.fold_in(key, jax.lax.axis_index(AXIS)), steps)  # each device its own
        return jax.lax.scan(body, state, keys)[0]

    return run


def breakdown(cfg, repeats: int) -> dict[str, float]:
    """Milliseconds per iteration of each of :data:`STAGES` for ``cfg`` (see the module)."""
    import jax

    from mjx_biped import ppo_iteration

    s = Setup(cfg)
    key = jax.random.PRNGKey(2)
    batched_physics = s.env.batched(s.env.physics_step)
    physics = s.on_mesh(_random_steps(lambda st, a: st.replace(pipeline_state=batched_physics(st, a)), s.steps),
                        (s.shard, s.rep), s.shard)  # fmt: skip
    env_alone = s.on_mesh(_random_steps(s.wrapper.step, s.steps), (s.shard, s.rep), s.shard)
    collect = s.on_mesh(ppo_iteration.make_collector(cfg, s.networks, s.wrapper, s.layout.envs_per_device,
                                                     s.layout.unrolls), (s.rep, s.shard, s.rep),
                        (s.shard, s.shard))  # fmt: skip
    plain = dataclasses.replace(cfg, ppo=dataclasses.replace(cfg.ppo, symmetry="none"))
    learners = {name: s.on_mesh(ppo_iteration.make_learner(c, s.networks, s.optimizer, s.maps),
                                (s.rep, s.shard, s.rep), (s.rep, s.rep))
                for name, c in (("plain", plain), ("config", cfg))}  # fmt: skip
    chunk = s.on_mesh(ppo_iteration.make_chunk(ppo_iteration.make_iteration(
        cfg, s.networks, s.optimizer, s.wrapper, s.maps, s.layout.envs_per_device, s.layout.unrolls)),
        (s.rep, s.shard, s.rep), (s.rep, s.shard, s.rep, s.rep))  # fmt: skip
    t = {"physics": timed(physics, (s.envs, key), repeats, lambda st: st.obs),
         "env": timed(env_alone, (s.envs, key), repeats, lambda st: st.obs),
         "collect": timed(collect, (s.ts, s.envs, key), repeats, lambda out: out[1].observation)}  # fmt: skip
    _, data = collect(s.ts, s.envs, key)
    for name, learn in learners.items():
        t[name] = timed(learn, (s.ts, data, key), repeats, lambda out: out[1])
    t["iteration"] = timed(chunk, (s.ts, s.envs, 1), repeats, lambda out: out[3])
    t["eval"] = _eval_share(cfg, s, repeats)
    ms = {k: 1000.0 * v for k, v in t.items()}
    return {"physics": ms["physics"], "env rest": ms["env"] - ms["physics"], "inference": ms["collect"] - ms["env"],
            "update": ms["plain"], "symmetry": ms["config"] - ms["plain"], "eval": ms["eval"],
            "other": ms["iteration"] - ms["collect"] - ms["config"], "iteration": ms["iteration"],
            "env_steps": s.layout.steps_per_iteration}  # fmt: skip


def _eval_share(cfg, s: Setup, repeats: int) -> float:
    """Seconds of one evaluation spread over the iterations between two (0 without evaluation)."""
    import jax
    from brax.training.agents.ppo import networks as ppo_networks

    from mjx_biped import ppo_iteration
    from mjx_biped.mjx_rollout import evaluation_rates, run_episodes

    every = cfg.train.eval_every_steps
    if not every:
        return 0.0
    policy = ppo_networks.make_inference_fn(s.networks)(ppo_iteration.params_of(jax.device_get(s.ts)),
                                                         deterministic=True)  # fmt: skip
    key = jax.random.PRNGKey(3)
    run = jax.jit(lambda k: evaluation_rates(run_episodes(s.env, lambda o: policy(o, k)[0],
                                                          jax.random.split(k, cfg.train.eval_episodes))))  # fmt: skip
    return timed(run, (key,), repeats) * s.layout.steps_per_iteration / every


def plot(rows: list[dict], out: Path) -> None:
    from mjx_biped.plotting import _plt, _save

    plt = _plt()
    fig, ax = plt.subplots(figsize=(7.5, 4.5))
    x = np.arange(len(rows))
    bottom = np.zeros(len(rows))
    for stage in STAGES:
        share = np.array([max(r[stage], 0.0) / r["total"] * 100.0 for r in rows])
        ax.bar(x, share, bottom=bottom, label=stage)
        bottom += share
    ax.set_xticks(x, [f"{r['num_envs']} envs" for r in rows])
    ax.set_ylabel("share of a training iteration's time (%)")
    ax.set_title("Where a PPO iteration's time goes")
    ax.legend(loc="center left", bbox_to_anchor=(1.0, 0.5))
    _save(fig, out, 110)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--config", default="paper")
    p.add_argument("--num-envs", type=int, nargs="+", default=[2048, 8192, 32768])
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="config override")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--plot", type=Path, help="write the stacked bars to this PNG")
    p.add_argument("--no-record", action="store_true")
    args = p.parse_args(argv)
    if args.repeats < 1 or min(args.num_envs) < 1:
        p.error("--repeats and --num-envs must be >= 1")
    from mjx_biped.config import load_config, parse_override

    overrides = [parse_override(s) for s in args.set]
    rows, table = [], []
    for n in args.num_envs:
        cfg = load_config(args.config, [*sized(args.config, n, overrides), ("curriculum.stages", [])])
        ms = breakdown(cfg, args.repeats)
        total = sum(max(ms[k], 0.0) for k in STAGES)
        rows.append({**ms, "num_envs": n, "total": total})
        table.append([n, *[f"{ms[k]:.1f}" for k in STAGES], f"{ms['iteration']:.1f}",
                      f"{ms['physics'] / total:.0%}", f"{ms['env_steps'] / (total / 1000.0):,.0f}"])  # fmt: skip
        print(table[-1], flush=True)
    headers = ["num_envs", *[f"{k} ms" for k in STAGES], "iteration ms (measured)", "physics share", "env steps/s"]
    text = markdown_table(headers, table)
    print(text)
    if args.plot:
        plot(rows, args.plot)
    if not args.no_record:
        append_results(f"Training iteration breakdown (benchmarks/train_breakdown.py): {args.config}", text,
                       "ms per PPO iteration, median of the repeats after a compile; env steps/s from the stages' sum "
                       "(eval included)")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
