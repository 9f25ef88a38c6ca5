"""Training end to end on the CPU: smoke run, outputs, SIGKILL + resume, SIGTERM, errors."""

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import JAX, ROOT, csv_rows
from conftest import run_train as _train


def test_smoke_run_writes_everything(smoke_run):
    out, stdout = smoke_run
    for name in ("config.yaml", "metrics.csv", "learning_curves.png", "policy.npz", "summary.json"):
        assert (out / name).is_file(), name
    assert any((out / "tb").iterdir())
    steps = sorted(int(p.name) for p in (out / "checkpoints").iterdir() if p.name.isdigit())
    assert steps[-1] == 2560 and len(steps) <= 2  # keep_checkpoints=2, final kept
    rows = csv_rows(out / "metrics.csv")
    assert [float(r["env_steps"]) for r in rows] == [640.0 * i for i in range(1, 5)]
    for key in ("episode/return", "episode/length", "episode/success", "episode/collision", "episode/fall",
                "episode/term/foot_force", "loss/total_loss", "sps"):  # fmt: skip
        assert key in rows[0]
    from mjx_biped.episode import FALL_CAUSE_KEYS

    for r in rows:  # the causes split the fall rate
        if float(r["episodes"]) > 0:
            split = sum(float(r[f"episode/fall/{k}"]) for k in FALL_CAUSE_KEYS)
            assert split == pytest.approx(float(r["episode/fall"]), abs=1e-6)
    assert "ETA" in stdout and "sps" in stdout
    summary = json.loads((out / "summary.json").read_text())
    assert summary["env_steps"] == 2560 and summary["time_to_first_step_s"] > 0


def test_export_cli_and_numpy_policy_match_jax(smoke_run, tmp_path):
    import jax
    import jax.numpy as jnp
    from brax.training.agents.ppo import networks as ppo_networks

    from mjx_biped.numpy_policy import NumpyPolicy
    from mjx_biped.ppo_iteration import make_networks
    from mjx_biped.run_dir import params_from_checkpoint

    out, _ = smoke_run
    r = subprocess.run([sys.executable, "-m", "mjx_biped.export", str(out), "-o", str(tmp_path / "p.npz")],
                       capture_output=True, text=True, timeout=300)  # fmt: skip
    assert r.returncode == 0, r.stderr
    pol = NumpyPolicy(tmp_path / "p.npz")
    assert pol.meta["env_steps"] == 2560 and pol.obs_mode == "paper"
    assert pol.meta["impl"] == "jax"  # from the checkpoint, as the trainer's own export records it
    cfg, params, meta = params_from_checkpoint(out)
    infer = ppo_networks.make_inference_fn(make_networks(cfg, meta["obs_size"], 12))(params, deterministic=True)
    rng = np.random.default_rng(0)
    # observations around the normalizer's statistics, so the MLP is not saturated
    obs = (pol.obs_mean + pol.obs_std * rng.normal(size=(512, pol.observation_size))).astype(np.float32)
    ref = np.asarray(infer(jnp.asarray(obs), jax.random.PRNGKey(0))[0])
    got = pol(obs)
    assert np.std(ref) > 1e-3
    np.testing.assert_allclose(got, ref, atol=1e-5)


def test_export_step_picks_that_checkpoint_and_annotate_keeps_the_weights(smoke_run, tmp_path, capsys):
    from mjx_biped.export import annotate_policy
    from mjx_biped.export import main as export_main
    from mjx_biped.numpy_policy import NumpyPolicy
    from mjx_biped.run_dir import params_from_checkpoint

    out, _ = smoke_run
    assert export_main([str(out), "-o", str(tmp_path / "early.npz"), "--step", "1280"]) == 0
    assert export_main([str(out), "-o", str(tmp_path / "last.npz")]) == 0
    early, last = NumpyPolicy(tmp_path / "early.npz"), NumpyPolicy(tmp_path / "last.npz")
    assert early.meta["env_steps"] == 1280 and last.meta["env_steps"] == 2560
    _, params, _ = params_from_checkpoint(out, 1280)
    first = np.asarray(params[1]["params"]["hidden_0"]["kernel"])
    np.testing.assert_array_equal(early.weights[0], first)
    assert not np.array_equal(early.weights[0], last.weights[0])
    capsys.readouterr()
    assert export_main([str(out), "-o", str(tmp_path / "x.npz"), "--step", "999"]) == 2
    assert "999" in capsys.readouterr().err and not (tmp_path / "x.npz").exists()
    before = dict(np.load(tmp_path / "early.npz"))
    annotate_policy(tmp_path / "early.npz", {"note": "kept elsewhere"})
    after = dict(np.load(tmp_path / "early.npz"))
    assert set(before) == set(after) and all(np.array_equal(before[k], after[k]) for k in before if k != "meta_json")
    meta = NumpyPolicy(tmp_path / "early.npz").meta
    assert meta["note"] == "kept elsewhere" and meta["env_steps"] == 1280


def test_unnormalised_observations_export_as_identity_and_match_jax(tmp_path):
    """normalize_observations: false trains on raw inputs; the export says so (mean 0, std 1) and agrees."""
    import jax
    import jax.numpy as jnp
    from brax.training.agents.ppo import networks as ppo_networks

    from mjx_biped import load_config
    from mjx_biped.export import export_policy
    from mjx_biped.numpy_policy import NumpyPolicy
    from mjx_biped.observation import observation_size
    from mjx_biped.ppo_iteration import init_train_state, make_networks, make_optimizer

    cfg = load_config("smoke", ["ppo.normalize_observations=false"])
    n = observation_size(cfg.env.obs_mode, cfg.env.scenario.max_obstacles)
    nets = make_networks(cfg, n, 12)
    ts = init_train_state(cfg, nets, n, make_optimizer(cfg), jax.random.PRNGKey(3))
    # a normaliser that would change every input, were it applied
    norm = ts.normalizer.replace(mean=ts.normalizer.mean + 5.0, std=ts.normalizer.std * 3.0)
    params = (norm, ts.params.policy, ts.params.value)
    pol = NumpyPolicy(export_policy(params, cfg, tmp_path / "p.npz"))
    assert np.all(pol.obs_mean == 0) and np.all(pol.obs_std == 1)
    obs = np.random.default_rng(0).normal(size=(64, n)).astype(np.float32)
    ref = ppo_networks.make_inference_fn(nets)(params, deterministic=True)(jnp.asarray(obs), jax.random.PRNGKey(0))[0]
    np.testing.assert_allclose(pol(obs), np.asarray(ref), atol=1e-5)
    assert np.std(np.asarray(ref)) > 1e-3


def test_export_of_missing_checkpoint_is_a_clear_error(tmp_path):
    r = subprocess.run([sys.executable, "-m", "mjx_biped.export", str(tmp_path), "-o", str(tmp_path / "p.npz")],
                       capture_output=True, text=True, timeout=120)  # fmt: skip
    assert r.returncode == 2 and "no checkpoint found" in r.stderr


def _opt_count(ckdir: Path, step: int) -> int:
    import orbax.checkpoint as ocp

    from mjx_biped.run_dir import params_from_checkpoint  # noqa: F401  (imports orbax lazily)

    mngr = ocp.CheckpointManager(ckdir.resolve(), options=ocp.CheckpointManagerOptions(read_only=True))
    tree = mngr.restore(step, args=ocp.args.Composite(state=ocp.args.StandardRestore()))["state"]
    counts = [v for k, v in _flatten(tree["optimizer"]) if k.endswith("count")]
    return int(np.asarray(counts[0]))


def _flatten(tree, prefix=""):
    if isinstance(tree, dict):
        for k, v in tree.items():
            yield from _flatten(v, f"{prefix}/{k}")
    elif isinstance(tree, (list, tuple)):
        for i, v in enumerate(tree):
            yield from _flatten(v, f"{prefix}/{i}")
    else:
        yield prefix, tree


@pytest.mark.timeout(1200)
def test_sigkill_then_resume_continues(smoke_run, tmp_path):
    out = tmp_path / "run"
    origin, _ = smoke_run  # a warm start, so the resume must also keep where it started from
    # on C MuJoCo (impl=c), from the MJX smoke run: a killed impl=c run resumes like any other, here on MJX
    # (a resume may change the simulator; MJX's programs load from the session's cache, impl=c's compile)
    args = ["--config", "smoke", "--output", str(out), "--no-export", "--init-from", str(origin),
            "--set", "train.num_timesteps=100000", "--set", "train.log_every_steps=640",
            "--set", "train.checkpoint_every_steps=1280", "--set", "train.keep_checkpoints=10",
            "--set", "env.episode_length=40", "--set", "env.sim.impl=c"]  # fmt: skip
    proc = subprocess.Popen([sys.executable, str(ROOT / "train.py"), *args], cwd=tmp_path,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)  # fmt: skip
    ckdir = out / "checkpoints"
    deadline = time.monotonic() + 600
    try:
        while time.monotonic() < deadline:
            if ckdir.is_dir() and any(p.name.isdigit() for p in ckdir.iterdir()):
                break
            if proc.poll() is not None:
                pytest.fail(f"training exited early with {proc.returncode}")
            time.sleep(0.5)
        else:
            pytest.fail("no checkpoint within 600 s")
        time.sleep(1.0)
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    saved = sorted(int(p.name) for p in ckdir.iterdir() if p.name.isdigit())
    killed_at = saved[-1]
    rows_before = csv_rows(out / "metrics.csv")
    count_before = _opt_count(ckdir, killed_at)
    per_iter = 4 * 2  # num_minibatches * num_updates_per_batch of configs/smoke.yaml
    # the warm start's optimizer went on counting: the source's updates, then this run's
    assert count_before == _opt_count(origin / "checkpoints", 2560) + per_iter * (killed_at // 640)

    total = killed_at + 1280
    r = _train(["--resume", str(out), "--no-export", "--num-timesteps", str(total), *JAX], cwd=tmp_path)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-3000:]
    assert f"resumed {ckdir}" in r.stdout and f"at {killed_at:,} env steps" in r.stdout
    final = sorted(int(p.name) for p in ckdir.iterdir() if p.name.isdigit())[-1]
    assert final == total
    # the optimizer continued: its step count grew by exactly the updates of the new iterations
    iters = (total - killed_at) // 640
    assert _opt_count(ckdir, final) == count_before + per_iter * iters
    # the curve continues from the checkpoint: no restart, no duplicate rows
    steps = [float(row["env_steps"]) for row in csv_rows(out / "metrics.csv")]
    assert steps == sorted(set(steps)) and steps[-1] == total
    # the rows up to the checkpoint are the killed run's own, unchanged; the ones it logged after it are gone
    kept = lambda rows: [(r["env_steps"], r["episode/return"]) for r in rows if float(r["env_steps"]) <= killed_at]  # noqa: E731
    assert kept(csv_rows(out / "metrics.csv")) == kept(rows_before) and len(kept(rows_before)) == killed_at // 640
    # the wall-clock continues too (time-to-success must count the earlier session)
    walls = {float(row["env_steps"]): float(row["wall_time_s"]) for row in csv_rows(out / "metrics.csv")}
    assert walls[total] > walls[killed_at], "wall-clock restarted at the resume"
    summary = json.loads((out / "summary.json").read_text())
    assert summary["init_from"] == str(origin / "checkpoints") and summary["init_env_steps"] == 2560
    # each session of the run is on record, with where it began
    assert [x["from_env_steps"] for x in summary["sessions"]] == [0, killed_at]
    assert all(x["commit"] and x["device"] and x["started"] for x in summary["sessions"])


def test_resume_rejects_changed_env(smoke_run, tmp_path):
    import shutil

    src, _ = smoke_run
    run = tmp_path / "copy"
    shutil.copytree(src, run)
    r = _train(["--resume", str(run), "--set", "env.episode_length=99"], cwd=tmp_path, timeout=300)
    assert r.returncode == 2
    assert (
        "env.episode_length" in r.stderr
        and "a resume may change train.*, env.sim.impl and env.sim.threads only" in r.stderr
    )


def test_corrupted_checkpoint_is_a_clear_error(smoke_run, tmp_path):
    import shutil

    src, _ = smoke_run
    run = tmp_path / "broken"
    shutil.copytree(src, run)
    # every checkpoint's arrays overwritten (an older intact one would be resumed from: test_atomic.py)
    for f in (run / "checkpoints").glob("*/state/**/*"):
        if f.is_file():
            f.write_bytes(b"garbage")
    r = _train(["--resume", str(run), "--num-timesteps", "5120"], cwd=tmp_path, timeout=300)
    assert r.returncode == 2, r.stderr[-2000:]
    err = [line for line in r.stderr.splitlines() if line.startswith("error:")]
    assert len(err) == 1 and "no intact checkpoint" in err[0] and "is damaged: state/" in err[0], err
    assert "Traceback" not in r.stderr


def test_existing_output_needs_resume(smoke_run, tmp_path):
    out, _ = smoke_run
    r = _train(["--config", "smoke", "--output", str(out)], cwd=tmp_path, timeout=120)
    assert r.returncode == 2 and "--resume" in r.stderr


def test_init_from_warm_starts_a_changed_task(smoke_run):
    import jax

    from mjx_biped.config import ConfigError, load_config
    from mjx_biped.ppo_iteration import init_train_state
    from mjx_biped.run_dir import restore_train_state
    from mjx_biped.training import Trainer

    run, _ = smoke_run
    cfg = load_config(run / "config.yaml", [("env.episode_length", 50)])  # another task, same networks
    trainer = Trainer(cfg, None, verbose=False, init_from=run)
    fresh = init_train_state(cfg, trainer.networks, trainer.obs_size, trainer.optimizer, jax.random.PRNGKey(5))
    warm, steps = trainer._warm_start(fresh)
    saved, _ = restore_train_state(run / "checkpoints", fresh)
    assert steps == 2560
    for a, b in zip(jax.tree.leaves((warm.params, warm.normalizer, warm.optimizer)),
                    jax.tree.leaves((saved.params, saved.normalizer, saved.optimizer))):  # fmt: skip
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    np.testing.assert_array_equal(np.asarray(warm.rng), np.asarray(fresh.rng))

    other = load_config(run / "config.yaml", [("env.obs_mode", "relative")])
    t2 = Trainer(other, None, verbose=False, init_from=run)
    with pytest.raises(ConfigError, match="observation/action sizes"):
        t2._warm_start(init_train_state(other, t2.networks, t2.obs_size, t2.optimizer, jax.random.PRNGKey(0)))
    with pytest.raises(ConfigError, match="--init-from"):
        Trainer(cfg, run, resume=True, verbose=False, init_from=run)


@pytest.mark.timeout(900)
def test_sigterm_mid_call_stops_within_seconds_with_a_checkpoint_and_a_policy(tmp_path):
    """A call takes far longer than the stop may: the run drops it, checkpoints the last finished one."""
    out = tmp_path / "run"
    # calls of 640 iterations (about 30 s on 2 cores, 6 x the stop's 5 s grace; 128 were 6 s once impl=c's host
    # step became an XLA custom call, and the second call then ended within the grace): SIGTERM lands inside it
    sets = [
        "train.num_timesteps=1300000",
        "train.iterations_per_call=640",
        "env.episode_length=40",
        "train.checkpoint_every_steps=1",
        "env.sim.impl=c",  # JAX runs a program that calls the host within the call: the stop must still be seen
    ]
    args = ["--config", "smoke", "--output", str(out), *[a for s in sets for a in ("--set", s)]]
    proc = subprocess.Popen([sys.executable, str(ROOT / "train.py"), *args], cwd=tmp_path, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT)  # fmt: skip
    lines, drop_s = [], None
    try:
        for line in proc.stdout:
            lines.append(line)
            if "first call done" in line:
                break
        time.sleep(3.0)  # inside the second call now
        t0 = time.monotonic()
        proc.send_signal(signal.SIGTERM)
        for line in proc.stdout:
            lines.append(line)
            if "SIGTERM: stopping; the call in progress is dropped" in line:
                drop_s = time.monotonic() - t0
                break
        rest, _ = proc.communicate(timeout=180)
        exit_s = time.monotonic() - t0
    finally:
        if proc.poll() is None:
            proc.kill()
    text = "".join(lines) + rest
    assert proc.returncode == 0, text[-3000:]
    # The loop gives a call 5 s of grace; waiting for the call instead would take the rest of its
    # ~30 s, and so would the outputs or the exit if anything in them queued behind it on the device.
    assert drop_s is not None and drop_s < 20, f"the stop was seen after {drop_s} s"
    assert exit_s < 35, f"the process exited {exit_s:.1f} s after SIGTERM"
    steps = sorted(int(p.name) for p in (out / "checkpoints").iterdir() if p.name.isdigit())
    assert steps == [640 * 640]  # the first call's state: the dropped one (had it been waited for) is not saved
    assert (out / "policy.npz").is_file() and (out / "summary.json").is_file()


def test_library_train_follows_the_cli_rules(smoke_run, tmp_path):
    from mjx_biped import load_config, train
    from mjx_biped.config import ConfigError

    out, _ = smoke_run
    with pytest.raises(ConfigError, match="already holds a run"):
        train(load_config("smoke"), output=out, verbose=False)
    with pytest.raises(ConfigError, match="is a file"):
        train(load_config("smoke"), output=out / "policy.npz", verbose=False)
    # the smoke run's env (conftest.TINY): its compiled programs come from the session's cache
    cfg = load_config("smoke", ["train.num_timesteps=640", "train.log_every_steps=640", "env.episode_length=40",
                                *JAX[1::2]])  # fmt: skip
    result = train(cfg, output=tmp_path / "lib", verbose=False)
    assert result.policy_path == tmp_path / "lib" / "policy.npz" and result.policy_path.is_file()
    for name in ("config.yaml", "metrics.csv", "summary.json", "learning_curves.png"):
        assert (tmp_path / "lib" / name).is_file(), name


def test_a_run_also_checkpoints_by_wall_clock(smoke_run, tmp_path):
    from mjx_biped import load_config, train
    from mjx_biped.config import ConfigError

    def saved(every_s, steps, name):
        sets = [f"train.num_timesteps={steps}", "train.log_every_steps=640", "env.episode_length=40",
                "train.checkpoint_every_steps=1000000", "train.keep_checkpoints=5",
                f"train.checkpoint_every_s={every_s}", *JAX[1::2]]  # fmt: skip
        train(load_config("smoke", sets), output=tmp_path / name, verbose=False, export=False)
        return sorted(int(p.name) for p in (tmp_path / name / "checkpoints").iterdir() if p.name.isdigit())

    assert saved(1e-6, 1920, "by_time") == [640, 1280, 1920]  # every call ends "late"
    assert saved(0, 1280, "by_steps") == [1280]  # by steps only: just the final one
    with pytest.raises(ConfigError, match="checkpoint_every_s"):
        load_config("smoke", ["train.checkpoint_every_s=-1"])


def test_checkpoints_record_versions_and_warn_when_they_differ(smoke_run, tmp_path):
    import shutil

    from mjx_biped import checkpoint as ckpt
    from mjx_biped.provenance import versions

    src, _ = smoke_run
    run = tmp_path / "old"
    shutil.copytree(src, run)
    last = max((p for p in (run / "checkpoints").iterdir() if p.name.isdigit()), key=lambda p: int(p.name))
    meta_file = last / "meta" / "metadata"
    meta = json.loads(meta_file.read_text())
    assert meta["versions"] == versions() and meta["commit"] and meta["device"]
    meta["versions"]["brax"] = "0.1.0"
    meta_file.write_text(json.dumps(meta))
    ckpt.write_manifest(last)  # as that version would have written it (an edit alone is damage)
    with pytest.warns(UserWarning, match=r"other library versions \(brax 0.1.0 -> "):
        ckpt.read_meta(run / "checkpoints")
    meta["format_version"] = 99
    meta_file.write_text(json.dumps(meta))
    ckpt.write_manifest(last)
    with pytest.raises(ckpt.CheckpointError, match="has format 99, this version reads format 1"):
        ckpt.read_meta(run / "checkpoints")


@pytest.mark.parametrize("scale", [0.5, 1.0])
def test_policy_std_scale_scales_the_exploration_not_the_mean(scale):
    import jax
    import jax.numpy as jnp
    from brax.training.acme import running_statistics, specs

    from mjx_biped.config import load_config
    from mjx_biped.ppo_iteration import make_networks

    nets = make_networks(load_config("smoke", [f"ppo.policy_std_scale={scale}"]), 7, 12)
    params = nets.policy_network.init(jax.random.PRNGKey(0))
    normalizer = running_statistics.init_state(specs.Array((7,), jnp.dtype("float32")))
    obs = jax.random.normal(jax.random.PRNGKey(1), (5, 7))
    loc, raw = np.split(np.asarray(nets.policy_network.apply(normalizer, params, obs)), 2, axis=-1)
    dist = nets.parametric_action_distribution.create_dist(jnp.concatenate([loc, raw], -1))
    softplus = np.log1p(np.exp(raw))
    np.testing.assert_allclose(np.asarray(dist.scale), scale * (softplus + 0.001), rtol=1e-5)
    np.testing.assert_allclose(np.asarray(dist.loc), loc)


@pytest.mark.timeout(60)
def test_the_commit_is_read_once_so_a_tree_that_moves_under_a_run_does_not_change_it(monkeypatch):
    import subprocess as sp

    from mjx_biped import provenance

    monkeypatch.delenv("MJX_BIPED_COMMIT", raising=False)
    provenance._git_commit.cache_clear()
    calls = []

    def fake_git(args, **kw):
        calls.append(args)
        out = {"rev-parse": "abc1234\n", "status": ""}[args[1]]
        return sp.CompletedProcess(args, 0, stdout=out, stderr="")

    monkeypatch.setattr(provenance.subprocess, "run", fake_git)
    try:
        assert provenance.commit() == "abc1234"
        calls_after_first = len(calls)
        assert provenance.commit() == "abc1234" and len(calls) == calls_after_first == 2
        monkeypatch.setenv("MJX_BIPED_COMMIT", "from-env")  # a tree without .git names its commit
        assert provenance.commit() == "from-env"
    finally:
        provenance._git_commit.cache_clear()
