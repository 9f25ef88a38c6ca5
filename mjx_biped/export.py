"""Checkpoint -> ``policy.npz`` for :class:`~mjx_biped.numpy_policy.NumpyPolicy`.

``python -m mjx_biped.export RUN_OR_CHECKPOINT_DIR -o policy.npz [--step N]``
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from mjx_biped import atomic
from mjx_biped.cli_common import OneLineParser, closed_stdout_ends_quietly
from mjx_biped.config import Config, dump_config
from mjx_biped.curriculum import trained_stage
from mjx_biped.numpy_policy import FORMAT_VERSION
from mjx_biped.observation import observation_size


def _dense_layers(policy_params) -> list[tuple[np.ndarray, np.ndarray]]:
    tree = policy_params["params"] if "params" in policy_params else policy_params
    names = sorted((k for k in tree if k.startswith("hidden_")), key=lambda k: int(k.split("_")[1]))
    if not names:
        raise ValueError(f"policy params have no hidden_* layers (keys: {list(tree)})")
    return [(np.asarray(tree[k]["kernel"]), np.asarray(tree[k]["bias"])) for k in names]


def export_policy(params: tuple, cfg: Config, out: str | Path, extra_meta: dict | None = None) -> Path:
    """Write ``policy.npz`` from (normalizer, policy params, value params) and the config."""
    from mjx_biped.robot_model import HALF_SITTING_DEG

    normalizer, policy, _ = params
    layers = _dense_layers(policy)
    env = cfg.env
    n_obs = observation_size(env.obs_mode, env.scenario.max_obstacles)
    if cfg.ppo.normalize_observations:
        mean = np.asarray(normalizer.mean, dtype=np.float32)
        std = np.asarray(normalizer.std, dtype=np.float32)
    else:
        mean, std = np.zeros(n_obs, np.float32), np.ones(n_obs, np.float32)
    if mean.shape != (n_obs,) or layers[0][0].shape[0] != n_obs:
        raise ValueError(f"params expect {layers[0][0].shape[0]} observations, the config gives {n_obs}")
    meta = {
        "activation": cfg.ppo.activation,
        "output": "tanh(first action_size outputs)",
        "action_size": 12,
        "observation_size": n_obs,
        "obs_mode": env.obs_mode,
        "num_obstacles": env.scenario.max_obstacles,
        "obs_layout": {"robot_state": [0, 29], "clock": [29, 31], "task": [31, n_obs]},
        "action_offset_deg": list(HALF_SITTING_DEG) * 2,
        "action_scale": env.sim.action_scale,
        "target_smoothing": env.sim.target_smoothing,
        "control_dt": env.sim.control_dt,
        "physics_dt": env.sim.physics_dt,
        "kp": list(env.sim.kp),
        "kd": list(env.sim.kd),
        "hidden": [int(w.shape[1]) for w, _ in layers[:-1]],
        **(extra_meta or {}),
    }
    arrays = {
        "format_version": np.int32(FORMAT_VERSION),
        "meta_json": np.array(json.dumps(meta)),
        "config_yaml": np.array(dump_config(cfg)),
        "obs_mean": mean,
        "obs_std": std,
        "num_layers": np.int32(len(layers)),
        "action_offset": np.deg2rad(np.array(meta["action_offset_deg"], np.float32)),
    }
    for i, (w, b) in enumerate(layers):
        arrays[f"w{i}"] = w.astype(np.float32)
        arrays[f"b{i}"] = b.astype(np.float32)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    atomic.write_with(out, lambda f: np.savez_compressed(f, **arrays))
    return out


PROVENANCE_KEYS = ("env_steps", "wall_time_s", "versions", "commit", "device", "host", "init_from", "init_env_steps",
                   "curriculum", "impl", "sessions")  # fmt: skip
# what a policy.npz records of its training: the above, with the stage under its own name
POLICY_PROVENANCE_KEYS = tuple("curriculum_stage" if k == "curriculum" else k for k in PROVENANCE_KEYS)


def provenance_of(meta: dict) -> dict:
    """What a policy file records of the checkpoint it came from (training steps, time, versions, origin)."""
    out = {k: meta.get(k) for k in PROVENANCE_KEYS}
    out["curriculum_stage"] = out.pop("curriculum")
    if out["curriculum_stage"] is not None:
        out["curriculum_stage"] = {**out["curriculum_stage"], "trained_stage": trained_stage(meta)}
    return out


def checkpoint_stage_config(cfg: Config, meta: dict) -> Config:
    """``cfg`` with the env of the curriculum stage the checkpoint's weights trained in last."""
    import dataclasses

    from mjx_biped.config import stage_env

    stage = trained_stage(meta)
    if stage is None or not cfg.curriculum.stages:
        return cfg
    return dataclasses.replace(cfg, env=stage_env(cfg.env, cfg.curriculum, stage))


def annotate_policy(path: str | Path, extra_meta: dict) -> Path:
    """Add metadata to an existing policy.npz (for example provenance recorded elsewhere); weights untouched."""
    path = Path(path)
    with np.load(path, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    meta = json.loads(str(arrays["meta_json"]))
    meta.update(extra_meta)
    arrays["meta_json"] = np.array(json.dumps(meta))
    atomic.write_with(path, lambda f: np.savez_compressed(f, **arrays))
    return path


def output_problem(out: Path) -> str | None:
    """Why ``out`` cannot be written as a policy file, or None."""
    import os

    if out.is_dir():
        return "is a directory; give a file name ending in .npz"
    if out.suffix != ".npz":
        return "must end in .npz"
    parent = next((p for p in out.parents if p.exists()), Path("."))
    if not parent.is_dir():
        return f"{parent} is a file, not a directory"
    if not os.access(parent, os.W_OK):
        return f"{parent} is not writable"
    return None


@closed_stdout_ends_quietly
def main(argv: list[str] | None = None) -> int:
    p = OneLineParser(prog="python -m mjx_biped.export", description="Export a checkpoint to policy.npz")
    p.add_argument("checkpoint", type=Path, help="run directory or its checkpoints/ directory")
    p.add_argument("-o", "--output", type=Path, default=Path("policy.npz"), help="the .npz to write")
    p.add_argument("--step", type=int, help="checkpoint step (default: latest)")
    args = p.parse_args(argv)
    bad = output_problem(args.output)
    if bad:
        print(f"error: --output {args.output}: {bad}", file=sys.stderr)
        return 2
    from mjx_biped.checkpoint import CheckpointError
    from mjx_biped.run_dir import params_from_checkpoint

    try:
        cfg, params, meta = params_from_checkpoint(args.checkpoint, args.step)
    except CheckpointError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    out = export_policy(params, checkpoint_stage_config(cfg, meta), args.output, provenance_of(meta))
    print(f"exported {args.checkpoint} ({meta['env_steps']:,} env steps) -> {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
