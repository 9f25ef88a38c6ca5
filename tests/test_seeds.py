"""Seeds and recipes trained together (mjx_biped.seeds, recipes): each member learns from its own envs only, with
its own traced recipe, and the study's files."""

import json
import sys

import numpy as np
import pytest
from conftest import ROOT, csv_rows

SET = [("train.num_envs", 8), ("train.num_timesteps", 2560), ("train.log_every_steps", 1280),
       ("env.episode_length", 40), ("train.eval_every_steps", 1280), ("train.eval_episodes", 4)]  # fmt: skip


@pytest.fixture(scope="module")
def cfg():
    from mjx_biped import load_config

    return load_config("smoke", SET)


@pytest.fixture(scope="module")
def batched(cfg):
    from mjx_biped.recipes import members
    from mjx_biped.seeds import _Batched

    return _Batched(cfg, members(cfg, [("", [])], [0, 5]))


@pytest.mark.timeout(600)
def test_each_seed_learns_from_its_own_envs_only(cfg, batched):
    """Changing seed 5's envs (odd flat indices) changes its update and leaves seed 0's bit-identical."""
    import jax

    from mjx_biped.ppo_iteration import init_train_state

    def one_call(touch_odd: bool):
        rep, env_state = batched.start()
        if touch_odd:
            env_state = env_state.replace(obs=env_state.obs.at[1::2].add(0.5))
        ts, _, loss_m, sums = batched.chunk(rep, env_state, np.int32(1))
        return jax.device_get((ts.params.policy, sums["steps"]))

    (plain, steps), (touched, _) = one_call(False), one_call(True)
    np.testing.assert_array_equal(steps, [8 * 8 * 10] * 2)  # 8 unrolls of 10 steps of 8 envs, per seed
    leaves = lambda tree, s: [np.asarray(x[s]) for x in jax.tree.leaves(tree)]  # noqa: E731
    for a, b in zip(leaves(plain, 0), leaves(touched, 0)):
        np.testing.assert_array_equal(a, b)
    assert any(not np.array_equal(a, b) for a, b in zip(leaves(plain, 1), leaves(touched, 1)))
    # each seed starts from the weights train.py --seed s starts from
    rep, _ = batched.start()
    single = init_train_state(cfg, batched.networks, batched.env.observation_size, batched.optimizer,
                              jax.random.PRNGKey(5))  # fmt: skip
    for a, b in zip(leaves(rep.params.policy, 1), jax.tree.leaves(single.params.policy)):
        np.testing.assert_array_equal(a, np.asarray(b))


@pytest.fixture(scope="module")
def plain_study(cfg, tmp_path_factory):
    from mjx_biped.seeds import train_seeds

    out = tmp_path_factory.mktemp("plain")
    return train_seeds(cfg, [0, 5], out / "study", verbose=False), out


@pytest.mark.timeout(900)
def test_seed_study_writes_each_seeds_run(plain_study):
    from mjx_biped.numpy_policy import NumpyPolicy

    study, tmp_path = plain_study
    assert study.env_steps == 2560 and study.seeds == [0, 5] and not study.stopped
    summary = json.loads((tmp_path / "study" / "seeds.json").read_text())
    assert summary["seeds"] == [0, 5] and len(summary["final"]) == 2 and "commit" in summary
    assert (tmp_path / "study" / "seeds.png").stat().st_size > 0
    for s in (0, 5):
        d = tmp_path / "study" / f"seed_{s}"
        rows = (d / "metrics.csv").read_text().splitlines()
        assert len(rows) == 3 and "eval/success_rate" in rows[0]  # header + 2 calls, each evaluated
        pol = NumpyPolicy(d / "policy.npz")
        assert pol.meta["seed"] == s and pol.meta["env_steps"] == 2560
        assert json.loads((d / "summary.json").read_text())["seed"] == s
    # the two seeds' weights differ: they are two runs, not one copied
    a, b = (NumpyPolicy(tmp_path / "study" / f"seed_{s}" / "policy.npz") for s in (0, 5))
    assert not np.allclose(a.weights[0], b.weights[0])
    sys.path.insert(0, str(ROOT / "benchmarks"))
    import ablation

    row = ablation.run_row(tmp_path / "study" / "seed_0")
    assert row["env steps (M)"] == "0.0" and row["to 90% (M / s)"] == "not reached"


@pytest.mark.timeout(900)
def test_a_culled_member_stops_and_the_others_carry_on_as_if_it_had_never_been_there(cfg, plain_study, tmp_path,
                                                                                    monkeypatch):  # fmt: skip
    """The rule's verdict forced (seed 0 lags at half the budget; the rule itself: tests/test_culling.py): seed 0
    stops there with its policy and a summary line, and seed 5, trained on alone in a population of one with
    its own training state and envs, ends with the weights it has in the study that culled nobody."""
    from mjx_biped import seeds, study_loop
    from mjx_biped.culling import CullRule
    from mjx_biped.numpy_policy import NumpyPolicy

    judged = []
    monkeypatch.setattr(study_loop, "lagging", lambda scores, rule: judged.append(list(scores)) or [0])
    study = seeds.train_seeds(cfg, [0, 5], tmp_path / "culled", verbose=False, cull=CullRule(at=(0.5,)))
    assert len(judged) == 1 and len(judged[0]) == 2 and all(0 <= x <= 1 for x in judged[0])
    assert list(study.culled) == ["seed_0"] and study.culled["seed_0"]["env_steps"] == 1280
    assert study.saved_env_steps == 1280 and study.env_steps == 2560
    d0, d5 = tmp_path / "culled" / "seed_0", tmp_path / "culled" / "seed_5"
    assert len((d0 / "metrics.csv").read_text().splitlines()) == 2  # header + the call before the cull
    assert len((d5 / "metrics.csv").read_text().splitlines()) == 3
    assert NumpyPolicy(d0 / "policy.npz").meta["env_steps"] == 1280
    assert json.loads((d0 / "summary.json").read_text())["culled"]["saved_env_steps"] == 1280
    assert json.loads((tmp_path / "culled" / "seeds.json").read_text())["saved_share"] == pytest.approx(0.25)
    alone, together = NumpyPolicy(d5 / "policy.npz"), NumpyPolicy(plain_study[1] / "study" / "seed_5" / "policy.npz")
    assert alone.meta["env_steps"] == 2560
    for a, b in zip(alone.weights, together.weights):
        np.testing.assert_allclose(a, b, rtol=1e-4, atol=1e-5)


@pytest.mark.timeout(900)
def test_a_stopped_study_resumes_from_its_checkpoint_with_its_culled_members_left_out(cfg, tmp_path, monkeypatch):
    """Stopped by its time limit after its first call, where seed 0 was culled: the checkpoint holds seed 5
    alone; resumed, seed 5 goes on from those weights to the end, and seed 0's files stay as they were."""
    import jax

    from mjx_biped import seeds, study_loop, study_state
    from mjx_biped.culling import CullRule
    from mjx_biped.numpy_policy import NumpyPolicy

    monkeypatch.setattr(study_loop, "lagging", lambda scores, rule: [0])
    out = tmp_path / "cut"
    first = seeds.train_seeds(cfg, [0, 5], out, 1e-3, verbose=False, cull=CullRule(at=(0.5,)))
    assert first.stopped.startswith("time limit") and first.env_steps == 1280 and list(first.culled) == ["seed_0"]
    assert study_state.book_of(out)["active"] == ["seed_5"]
    stopped = NumpyPolicy(out / "seed_5" / "policy.npz")  # exported at the stop, from the checkpoint's state
    seed0 = [(out / "seed_0" / f).read_bytes() for f in ("metrics.csv", "policy.npz", "summary.json")]
    restored = []
    real = study_loop.StudyLoop._restored
    monkeypatch.setattr(study_loop.StudyLoop, "_restored", lambda self: restored.append(real(self)) or restored[-1])
    again = seeds.resume_seeds(out, verbose=False)
    assert len(restored) == 1 and jax.tree.leaves(restored[0].params)[0].shape[0] == 1  # seed 5 alone
    kernel = [np.asarray(x)[0] for x in jax.tree.leaves(restored[0].params.policy) if np.ndim(x) == 3][0]
    np.testing.assert_allclose(kernel, stopped.weights[0], rtol=1e-6)
    assert not again.stopped and again.env_steps == 2560 and list(again.culled) == ["seed_0"]
    assert again.saved_env_steps == 1280 and again.wall_time_s > first.wall_time_s
    assert [(out / "seed_0" / f).read_bytes() for f in ("metrics.csv", "policy.npz", "summary.json")] == seed0
    assert [int(float(r["env_steps"])) for r in csv_rows(out / "seed_5" / "metrics.csv")] == [1280, 2560]
    done = NumpyPolicy(out / "seed_5" / "policy.npz")
    assert done.meta["env_steps"] == 2560 and not np.allclose(done.weights[0], stopped.weights[0])
    summary = json.loads((out / "seeds.json").read_text())
    assert summary["saved_share"] == pytest.approx(0.25) and summary["cull"]["at"] == [0.5]
    with pytest.raises(seeds.ConfigError, match="not a resumable seed study"):
        seeds.resume_seeds(out / "seed_5", verbose=False)


def test_seed_study_refuses_bad_inputs(cfg, tmp_path):
    from mjx_biped.config import ConfigError
    from mjx_biped.seeds import train_seeds

    for seeds, word in (([], "at least one"), ([1, 1], "each seed once"), ([-1], ">= 0")):
        with pytest.raises(ConfigError, match=word):
            train_seeds(cfg, seeds, tmp_path / "x")
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "f").write_text("x")
    with pytest.raises(ConfigError, match="not empty"):
        train_seeds(cfg, [0], tmp_path / "full")
    from mjx_biped import load_config

    with pytest.raises(ConfigError, match="eval_every_steps"):
        train_seeds(load_config("smoke"), [0], tmp_path / "y")


@pytest.mark.timeout(900)
def test_a_members_recipe_is_traced_and_changes_that_member_only(cfg, batched):
    """A population of the base and a learning-rate recipe, against the same two members with the rate in the
    config itself (nothing traced): one call gives each member the same update (float32 tolerance), and the
    base member's update is bit-identical to a plain seed study's (seed 0 of seeds 0 and 5: the same envs)."""
    import jax

    from mjx_biped.config import load_config
    from mjx_biped.recipes import members
    from mjx_biped.seeds import _Batched

    fast = ("ppo.learning_rate", 4 * cfg.ppo.learning_rate)
    traced = _Batched(cfg, members(cfg, [("base", []), ("fast", [fast])], [0]))
    assert traced.chunk is not None and traced.members[1].config.ppo.learning_rate == fast[1]
    static = _Batched(load_config("smoke", [*SET, fast]), members(load_config("smoke", [*SET, fast]),
                                                                  [("a", []), ("b", [])], [0]))  # fmt: skip
    plain = batched  # seeds 0 and 5 of the base: member 0 has the same start, envs and keys

    def one_call(b):
        rep, env_state = b.start()
        start = [np.asarray(x) for x in jax.tree.leaves(jax.device_get(rep.params.policy))]
        ts, _, _, _ = b.chunk(rep, env_state, np.int32(1))
        return start, [np.asarray(x) for x in jax.tree.leaves(jax.device_get(ts.params.policy))]

    (w0, t), (_, s), (_, p) = one_call(traced), one_call(static), one_call(plain)
    for a, b, c in zip(t, s, p):
        np.testing.assert_array_equal(a[0], c[0])  # the base member: the same program's answer
        np.testing.assert_allclose(a[1], b[1], rtol=1e-5, atol=1e-6)  # the fast member: traced = configured
        assert a.shape[0] == 2
    # both start from seed 0's weights; Adam's steps scale with the rate: the fast member moved ~4x as far
    moved = [sum(float(np.linalg.norm(a[i] - w[i])) for a, w in zip(t, w0)) for i in (0, 1)]
    assert 2.5 * moved[0] < moved[1] < 6 * moved[0], moved


def test_recipes_refuse_what_cannot_be_traced_in_one_line(cfg):
    from mjx_biped.config import ConfigError
    from mjx_biped.recipes import members, parse_recipe

    name, pairs = parse_recipe("std0.4+sym:ppo.policy_std_scale=0.4,ppo.symmetry=loss,env.reward.w_distance=2")
    assert name == "std0.4+sym" and pairs == [("ppo.policy_std_scale", 0.4), ("ppo.symmetry", "loss"),
                                              ("env.reward.w_distance", 2)]  # fmt: skip
    refused = [("wide:ppo.policy_hidden=[512,512]", "ppo.policy_hidden"), ("n:train.num_envs=64", "train.num_envs"),
               ("o:env.obs_mode=relative", "env.obs_mode"), ("bad name:", "--recipe")]  # fmt: skip
    for bad, field in refused:
        with pytest.raises(ConfigError) as e:
            parse_recipe(bad)
        assert e.value.field == field and "\n" not in str(e.value)
    with pytest.raises(ConfigError, match="each recipe name once"):
        members(cfg, [("a", []), ("a", [])], [0])
    with pytest.raises(ConfigError, match=r"each seed once, got \[3, 1, 3\]"):
        members(cfg, [("a", [])], [3, 1, 3])
    with pytest.raises(ConfigError, match="ppo.learning_rate"):
        members(cfg, [("a", [("ppo.learning_rate", -1.0)])], [0])  # each member's config validated
    ms = members(cfg, [("base", []), ("sym", [("ppo.symmetry", "loss")])], [0, 1])
    assert [m.name for m in ms] == ["base/seed_0", "base/seed_1", "sym/seed_0", "sym/seed_1"]
    from mjx_biped.recipes import program_config, traced_values

    prog = program_config(cfg, ms)
    assert prog.ppo.symmetry == "loss" and list(traced_values(prog, ms)["symmetry_coef"]) == [0, 0, 1, 1]
    assert traced_values(cfg, members(cfg, [("", [])], [0, 1])) is None  # a seed study: nothing traced


def test_evaluation_rates_per_group_against_numpy():
    import jax.numpy as jnp

    from mjx_biped.episode import OUTCOMES
    from mjx_biped.mjx_rollout import evaluation_rates

    rng = np.random.default_rng(0)
    n, S = 12, 3
    stats = {"outcome": rng.integers(0, 4, n * S), "fall_cause": rng.integers(0, 4, n * S),
             "reached": rng.random(n * S) < 0.5, "return": rng.normal(size=n * S),
             "length": rng.integers(1, 400, n * S), "start_distance": rng.uniform(1, 4, n * S),
             "final_distance": rng.uniform(0, 5, n * S)}  # fmt: skip
    got = evaluation_rates({k: jnp.asarray(v) for k, v in stats.items()}, S)
    for s in range(S):
        mine = lambda k, s=s: stats[k][s::S]  # noqa: E731  (episode i is group i % S)
        for code, name in enumerate(OUTCOMES):
            assert float(got[name][s]) == pytest.approx(np.mean(mine("outcome") == code))
        assert float(got["return"][s]) == pytest.approx(np.mean(mine("return")), rel=1e-6)
        assert float(got["reached"][s]) == pytest.approx(np.mean(mine("reached")))
        share = [min(1.0, max(0.0, 1 - f / d)) for f, d in zip(mine("final_distance"), mine("start_distance"))]
        assert float(got["progress"][s]) == pytest.approx(np.mean(share), rel=1e-5)
    one = evaluation_rates({k: jnp.asarray(v) for k, v in stats.items()})
    assert np.shape(one["success"]) == () and float(one["success"]) == pytest.approx(np.mean(stats["outcome"] == 0))
