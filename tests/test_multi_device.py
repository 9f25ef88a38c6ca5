"""Training over several devices (virtual CPU devices): the same run as on one, logs written once, resume.

A file of its own: its programs are its own (none is the smoke run's), so a worker can start on it while
another compiles the smoke run.
"""

import os
import subprocess
import sys

import numpy as np
import pytest
from conftest import csv_rows

EQUIV = """
import sys, numpy as np, jax, optax
import mjx_biped.training as tr
from mjx_biped import load_config
# plain SGD: Adam turns the float-rounding noise of a near-zero gradient entry into a full step
tr.make_optimizer = lambda cfg: optax.chain(optax.clip_by_global_norm(1.0), optax.sgd(1e-3))
sets = ["train.log_every_steps=160", "ppo.num_minibatches=1", "ppo.normalize_advantage=false",
        "env.episode_length=40", "ppo.unroll_length=10", "env.obs_mode=relative", "env.scenario.kind=random",
        "env.sim.impl=c"]
run = sys.argv[2] if len(sys.argv) > 2 else None  # a run directory: also write it, then resume it
t = tr.Trainer(load_config("smoke", sets + ["train.num_timesteps=320"]), run, export=False)
r = t.run()
leaves = [np.asarray(x) for x in jax.tree.leaves(r.params)]
init = tr.init_train_state(t.cfg, t.networks, t.obs_size, t.optimizer, jax.random.PRNGKey(t.cfg.train.seed))
nets = lambda p: [np.asarray(x) for x in jax.tree.leaves(p[1:])]  # policy and value weights, not the normaliser
moved = max(float(np.max(np.abs(a - b))) for a, b in zip(nets(r.params), nets(tr.params_of(init))))
np.savez(sys.argv[1], *leaves, spread=t.replica_spread, n=jax.device_count(), moved=moved,
         n_norm=len(jax.tree.leaves(r.params[0])))
if run:
    tr.Trainer(load_config("smoke", sets + ["train.num_timesteps=480"]), run, resume=True, export=False).run()
"""


@pytest.mark.timeout(1200)
def test_two_virtual_devices_match_one_write_once_and_resume(tmp_path):
    """Envs split over 2 devices: the devices' parameter copies stay identical, and the run is the
    one-device run up to float rounding (each env's noise comes from its global index). Its logs are
    written once, not per device, and it resumes on 2 devices."""
    from mjx_biped import load_config
    from mjx_biped.config import ConfigError
    from mjx_biped.training import Layout

    script = tmp_path / "equiv.py"
    script.write_text(EQUIV)
    out, run = {}, tmp_path / "multi"
    for n in (1, 2):
        flags = f"{os.environ.get('XLA_FLAGS', '')} --xla_force_host_platform_device_count={n}"  # conftest's too
        env = {**os.environ, "JAX_PLATFORMS": "cpu", "XLA_FLAGS": flags}
        args = [str(tmp_path / f"{n}.npz"), *([str(run)] if n == 2 else [])]
        r = subprocess.run([sys.executable, str(script), *args], capture_output=True, text=True, timeout=900,
                           env=env, cwd=tmp_path)  # fmt: skip
        assert r.returncode == 0, r.stderr[-3000:]
        out[n] = np.load(tmp_path / f"{n}.npz")
    assert int(out[2]["n"]) == 2 and float(out[2]["spread"]) == 0.0
    leaves = [k for k in out[1].files if k.startswith("arr_")]
    for k in leaves:
        np.testing.assert_allclose(out[2][k], out[1][k], rtol=1e-4, atol=2e-6, err_msg=k)
    # ... while training moved the networks' weights far further than that: the match says something
    weights = [f"arr_{i}" for i in range(int(out[1]["n_norm"]), len(leaves))]
    gap = max(float(np.max(np.abs(out[2][k] - out[1][k]))) for k in weights)
    assert float(out[1]["moved"]) > 100 * max(gap, 2e-6), (float(out[1]["moved"]), gap)

    assert "16 envs on 2 x cpu" in r.stdout and f"resumed {run / 'checkpoints'}" in r.stdout
    rows = csv_rows(run / "metrics.csv")
    assert [float(x["env_steps"]) for x in rows] == [160.0, 320.0, 480.0]  # written once, not per device
    steps = sorted(int(p.name) for p in (run / "checkpoints").iterdir() if p.name.isdigit())
    assert steps[-1] == 480
    with pytest.raises(ConfigError, match="cannot be split over 2 devices"):
        Layout.of(load_config("smoke", ["train.num_envs=3", "ppo.batch_size=3"]), 2)
