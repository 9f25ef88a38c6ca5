"""Offscreen rendering of a recorded episode to MP4, in its own process.

MuJoCo picks its OpenGL backend (``MUJOCO_GL``) when it is first imported,
and a missing backend can abort the process. So the rollout records the
episode's states and asks this module, in a child process per backend
(``egl``, then ``osmesa``, or the ``MUJOCO_GL`` the user set), to draw them.

    python -m mjx_biped.video --policy policy.npz --episode ep.npz --out ep.mp4
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np


def render_episode(policy_path: Path, qpos: np.ndarray, scenario_json: dict, out: Path, fps: float,
                   backends: list[str] | None = None) -> Path:  # fmt: skip
    """Write ``out`` or raise RuntimeError saying what was tried (``backends``: MUJOCO_GL values to try)."""
    if backends is None:
        backends = [os.environ["MUJOCO_GL"]] if os.environ.get("MUJOCO_GL") else ["egl", "osmesa"]
    errors = []
    with tempfile.TemporaryDirectory() as tmp:
        ep = Path(tmp) / "episode.npz"
        np.savez(ep, qpos=qpos, scenario=json.dumps(scenario_json), fps=fps)
        for backend in backends:
            env = {**os.environ, "MUJOCO_GL": backend, "PYOPENGL_PLATFORM": backend}
            r = subprocess.run(
                [sys.executable, "-m", "mjx_biped.video", "--policy", str(policy_path), "--episode", str(ep),
                 "--out", str(out)], capture_output=True, text=True, env=env,
            )  # fmt: skip
            if r.returncode == 0 and out.exists():
                return out
            tail = [line for line in (r.stderr or "").strip().splitlines() if line.strip()]
            errors.append(f"{backend}: {tail[-1] if tail else f'exit {r.returncode}'}")
    raise RuntimeError(
        "could not render the video (" + "; ".join(errors) + "). Offscreen rendering needs EGL (a GPU driver) or "
        "OSMesa (apt-get install libosmesa6) and imageio with ffmpeg (pip install -e '.[video]')"
    )


def _child(policy_path: Path, episode: Path, out: Path) -> int:
    import mujoco

    from mjx_biped import scenario as scenario_lib
    from mjx_biped.numpy_policy import NumpyPolicy
    from mjx_biped.rollout import MujocoRunner

    z = np.load(episode)
    policy = NumpyPolicy(policy_path)
    runner = MujocoRunner(policy.config().env, policy)
    runner.place(scenario_lib.from_json(json.loads(str(z["scenario"]))))
    model, data = runner.model, runner.data
    renderer = mujoco.Renderer(model, height=480, width=640)
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_TRACKING
    cam.trackbodyid = model.body("PELVIS_S").id
    cam.distance, cam.elevation, cam.azimuth = 4.0, -25.0, 150.0
    try:
        import imageio.v2 as imageio
    except ImportError:
        print("imageio is not installed: pip install -e '.[video]'", file=sys.stderr)
        return 3
    frames = []
    for q in z["qpos"]:
        data.qpos[:] = q
        mujoco.mj_forward(model, data)
        renderer.update_scene(data, camera=cam)
        frames.append(renderer.render().copy())
    imageio.mimwrite(out, frames, fps=float(z["fps"]), macro_block_size=1)
    return 0


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m mjx_biped.video")
    p.add_argument("--policy", type=Path, required=True)
    p.add_argument("--episode", type=Path, required=True)
    p.add_argument("--out", type=Path, required=True)
    a = p.parse_args(argv)
    return _child(a.policy, a.episode, a.out)


if __name__ == "__main__":
    sys.exit(main())
