"""Offscreen rendering of recorded frames to MP4, in its own process.

MuJoCo picks its OpenGL backend (``MUJOCO_GL``) when it is first imported,
and a missing backend can abort the process. So the rollout records the
episode (its model, a qpos per frame, the markers) and asks this module, in a
child process per backend (``egl``, then ``osmesa``, or the ``MUJOCO_GL`` the
user set), to draw them. It runs nothing: it draws the frames it is given.

    python -m mjx_biped.video --model ep.mjb --episode ep.npz --out ep.mp4
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

TRACKED_BODY = "PELVIS_S"  # the camera follows the robot's base


def render_episode(model, qpos: np.ndarray, mocap_pos: np.ndarray, out: Path, fps: float,
                   backends: list[str] | None = None) -> Path:  # fmt: skip
    """Write ``out`` from the frames given or raise RuntimeError saying what was tried.

    ``model``: the episode's ``mujoco.MjModel`` (obstacle sizes set); ``qpos``: one row per frame;
    ``mocap_pos``: the obstacle and destination markers; ``backends``: MUJOCO_GL values to try.
    """
    import mujoco

    if backends is None:
        backends = [os.environ["MUJOCO_GL"]] if os.environ.get("MUJOCO_GL") else ["egl", "osmesa"]
    errors = []
    with tempfile.TemporaryDirectory() as tmp:
        ep, mjb = Path(tmp) / "episode.npz", Path(tmp) / "model.mjb"
        mujoco.mj_saveModel(model, str(mjb), None)
        np.savez(ep, qpos=qpos, mocap_pos=mocap_pos, fps=fps)
        for backend in backends:
            env = {**os.environ, "MUJOCO_GL": backend, "PYOPENGL_PLATFORM": backend}
            r = subprocess.run(
                [sys.executable, "-m", "mjx_biped.video", "--model", str(mjb), "--episode", str(ep), "--out", str(out)],
                capture_output=True, text=True, env=env,
            )  # fmt: skip
            if r.returncode == 0 and out.exists():
                return out
            tail = [line for line in (r.stderr or "").strip().splitlines() if line.strip()]
            errors.append(f"{backend}: {tail[-1] if tail else f'exit {r.returncode}'}")
    raise RuntimeError(
        "could not render the video (" + "; ".join(errors) + "). Offscreen rendering needs EGL (a GPU driver) or "
        "OSMesa (apt-get install libosmesa6) and imageio with ffmpeg (pip install -e '.[video]')"
    )


def _child(model_path: Path, episode: Path, out: Path) -> int:
    import mujoco

    z = np.load(episode)
    model = mujoco.MjModel.from_binary_path(str(model_path))
    data = mujoco.MjData(model)
    renderer = mujoco.Renderer(model, height=480, width=640)
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_TRACKING
    cam.trackbodyid = model.body(TRACKED_BODY).id
    cam.distance, cam.elevation, cam.azimuth = 4.0, -25.0, 150.0
    try:
        import imageio.v2 as imageio
    except ImportError:
        print("imageio is not installed: pip install -e '.[video]'", file=sys.stderr)
        return 3
    frames = []
    data.mocap_pos[:] = z["mocap_pos"]
    for q in z["qpos"]:
        data.qpos[:] = q
        mujoco.mj_forward(model, data)
        renderer.update_scene(data, camera=cam)
        frames.append(renderer.render().copy())
    imageio.mimwrite(out, frames, fps=float(z["fps"]), macro_block_size=1)
    return 0


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m mjx_biped.video")
    p.add_argument("--model", type=Path, required=True, help="the episode's compiled model (.mjb)")
    p.add_argument("--episode", type=Path, required=True, help="npz: qpos per frame, mocap_pos, fps")
    p.add_argument("--out", type=Path, required=True)
    a = p.parse_args(argv)
    return _child(a.model, a.episode, a.out)


if __name__ == "__main__":
    sys.exit(main())
