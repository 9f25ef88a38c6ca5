"""Domain randomization (mjx_biped.perturb): draws in their ranges, each changing only its own part of the
simulation, seeds, the delay, pushes and noise, and MJX and C MuJoCo under the same perturbation."""

import dataclasses

import numpy as np
import pytest

from mjx_biped import perturb
from mjx_biped.config import ConfigError, load_config

# each quantity alone, at a range the robustness table uses, and the model fields it may change
ALONE = {
    "friction": ((0.5, 1.2), {"geom_friction"}),
    "mass_scale": ((0.9, 1.1), {"body_mass", "body_inertia"}),
    "com_offset": (0.03, {"body_ipos"}),
    "kp_scale": ((0.8, 1.2), {"actuator_gainprm", "actuator_biasprm"}),
    "kd_scale": ((0.8, 1.2), {"actuator_biasprm"}),
    "damping_scale": ((0.5, 2.0), {"dof_damping"}),
    "armature_scale": ((0.5, 2.0), {"dof_armature"}),
}


def _cfg(**perturbed):
    return load_config("paper", [(f"env.perturb.{k}", list(v) if isinstance(v, tuple) else v)
                                 for k, v in perturbed.items()])  # fmt: skip


@pytest.fixture(scope="module")
def runner_for():
    from mjx_biped.rollout import MujocoRunner

    return lambda cfg: MujocoRunner(cfg.env, policy=None)


def _draws(cfg, n, seed=0):
    from mjx_biped.robot_model import build_model

    model, info = build_model(cfg.env)
    rng = np.random.default_rng(seed)
    shapes = perturb.uniform_shapes(model.nbody)
    ps = [perturb.draw({k: rng.random(s) for k, s in shapes.items()}, cfg.env.perturb, 0.025) for _ in range(n)]
    return model, info, ps


@pytest.mark.parametrize("name", list(ALONE))
def test_each_draw_stays_in_its_range_and_changes_only_its_own_fields(name):
    value, fields = ALONE[name]
    model, info, ps = _draws(_cfg(**{name: value}), 300)
    nominal = perturb.nominal_fields(model)
    index = perturb.model_index(model, info)
    got = [perturb.model_fields(nominal, p, index) for p in ps]
    changed = {k for g in got for k in g if not np.array_equal(g[k], nominal[k])}
    assert changed == fields, (name, changed)
    drawn = np.array([getattr(p, name) for p in ps])
    lo, hi = (-value, value) if name == "com_offset" else value
    assert drawn.min() >= lo and drawn.max() <= hi
    # the range is used, not a corner of it
    assert drawn.min() < lo + 0.1 * (hi - lo) and drawn.max() > hi - 0.1 * (hi - lo)
    if name == "friction":
        ratio = np.array([g["geom_friction"][:, 0] / nominal["geom_friction"][:, 0] for g in got])
        np.testing.assert_allclose(ratio, np.repeat(drawn[:, None], model.ngeom, axis=1))
    if name == "kp_scale":  # gain and position bias move together: the servo keeps its set point
        g = got[0]
        np.testing.assert_allclose(g["actuator_gainprm"][:, 0], -g["actuator_biasprm"][:, 1])
    if name == "com_offset":
        moved = np.flatnonzero(np.any(got[0]["body_ipos"] != nominal["body_ipos"], axis=1))
        assert list(moved) == [info.pelvis_body]


def _settle(runner, p, steps=30):
    from mjx_biped import scenario as scenario_lib

    runner.reset(scenario_lib.paper_scenario(runner.cfg.scenario), np.random.default_rng(0), perturbation=p)
    prev = np.zeros(12)
    for _ in range(steps):
        runner.apply(prev, prev)
    return runner.data.qpos.copy(), runner.data.qfrc_actuator.copy()


@pytest.mark.parametrize("name", list(ALONE))
def test_each_model_draw_changes_the_c_mujoco_simulation(name, runner_for):
    """The robot standing still 0.75 s: at the range's far end it ends elsewhere than at the nominal model."""
    value, _ = ALONE[name]
    cfg = _cfg(**{name: value})
    runner = runner_for(cfg)
    _, _, ps = _draws(cfg, 1)
    p = ps[0]
    far = value if name == "com_offset" else value[1]
    p = p._replace(**{name: np.full_like(np.asarray(getattr(p, name), dtype=float), far)})
    q_nom, f_nom = _settle(runner, perturb.nominal(runner.model.nbody))
    q_far, f_far = _settle(runner, p)
    assert np.abs(q_far - q_nom).max() > 1e-6 or np.abs(f_far - f_nom).max() > 1e-4, name
    q_again, _ = _settle(runner, perturb.nominal(runner.model.nbody))
    np.testing.assert_array_equal(q_again, q_nom)  # the nominal model comes back whole


def test_a_seed_gives_the_same_draws_in_both_backends():
    import jax

    from mjx_biped.env import BipedEnv

    cfg = _cfg(friction=(0.5, 1.2), kp_scale=(0.8, 1.2), action_delay=(0, 2), push_impulse=(5.0, 10.0))
    env = BipedEnv(cfg)
    a, b, c = (env.draw_perturbation(jax.random.PRNGKey(k)) for k in (1, 1, 2))
    assert all(np.array_equal(x, y) for x, y in zip(a, b))
    assert not np.array_equal(a.kp_scale, c.kp_scale)
    _, _, first = _draws(cfg, 3, seed=5)
    _, _, again = _draws(cfg, 3, seed=5)
    assert all(np.array_equal(x, y) for p, q in zip(first, again) for x, y in zip(p, q))


def test_the_motors_get_the_action_of_delay_steps_ago(runner_for):
    cfg = _cfg(action_delay=(2, 2))
    runner = runner_for(cfg)
    _, _, ps = _draws(cfg, 1)
    runner.perturb_model(ps[0])
    assert int(ps[0].delay) == 2
    acts = [np.full(12, v) for v in (0.1, 0.2, 0.3, 0.4)]
    got = [runner.disturb(a, np.random.default_rng(0))[0] for a in acts]
    np.testing.assert_array_equal(np.array(got), [0.0, 0.0, 0.1, 0.2])
    assert int(runner.perturbation.delay) == 2


def test_a_side_push_moves_the_base_sideways_by_about_impulse_over_mass(runner_for):
    """30 N s from the side of a 62.4 kg robot: 0.48 m/s if it were free; measured 0.50-0.52 m/s of the
    base, in the pushed direction; pushes come every push_interval_s."""
    from mjx_biped import observation
    from mjx_biped import scenario as scenario_lib

    cfg = _cfg(push_impulse=(30.0, 30.0), push_interval_s=(0.25, 0.25), push_direction="side")
    runner = runner_for(cfg)
    runner.reset(scenario_lib.paper_scenario(cfg.env.scenario), np.random.default_rng(0))
    assert int(runner.perturbation.countdown) == 10
    d, prev, pushed = runner.data, np.zeros(12), []
    for _ in range(21):
        runner.disturb(prev, np.random.default_rng(1))
        pushed.append(np.linalg.norm(d.xfrc_applied[runner.info.pelvis_body, 0:3]) > 0)
        v_before = d.qvel[0:2].copy()
        runner.apply(prev, prev)
        if pushed[-1]:
            dv = d.qvel[0:2] - v_before
            side = observation.sideways_velocity(dv, d.qpos[3:7])
            assert 0.4 < abs(side) < 0.6 and abs(side) > 0.9 * np.linalg.norm(dv), (dv, side)
    assert [i for i, p in enumerate(pushed) if p] == [10, 20]
    assert runner.info.robot_mass == pytest.approx(62.4, abs=1.0)


def test_noise_falls_on_its_own_group_within_its_bound(runner_for):
    from mjx_biped import scenario as scenario_lib

    cfg = _cfg(noise_joint_pos=0.05, noise_positions=0.1)
    runner = runner_for(cfg)
    sc = scenario_lib.paper_scenario(cfg.env.scenario)
    phase = runner.reset(sc, np.random.default_rng(0))
    clean = runner.observe(phase, sc)
    diffs = np.array([runner.noisy(clean, np.random.default_rng(s)) - clean for s in range(200)])
    noisy_idx = np.flatnonzero(np.abs(diffs).max(axis=0) > 0)
    n = cfg.env.scenario.max_obstacles
    expected = np.r_[5:17, 31 : 31 + 2 * n + 2 + 2]  # joint angles; obstacles, destination, base x-y
    np.testing.assert_array_equal(noisy_idx, expected)
    assert np.abs(diffs[:, 5:17]).max() <= 0.05 and np.abs(diffs[:, 5:17]).max() > 0.045
    assert np.abs(diffs[:, 31:]).max() <= 0.1


@pytest.mark.parametrize("override, field", [
    ("env.perturb.action_delay=[0,3]", "env.perturb.action_delay"),
    ("env.perturb.friction=[1.2,0.5]", "env.perturb.friction"),
    ("env.perturb.com_offset=0.5", "env.perturb.com_offset"),
    ("env.perturb.push_direction=up", "env.perturb.push_direction"),
])  # fmt: skip
def test_bad_ranges_are_one_line_errors(override, field):
    with pytest.raises(ConfigError) as e:
        load_config("paper", [override])
    assert e.value.field == field and "\n" not in str(e.value)


@pytest.mark.timeout(900)
def test_mjx_and_c_mujoco_agree_on_a_perturbed_episode(stiff_cfg):
    """One perturbation (friction, masses, centre of mass, gains, damping, a 1-step delay) and one side push,
    the same actions: MJX and C MuJoCo stay within a few cm over 1 s, and the push moved both."""
    import jax
    import jax.numpy as jnp

    from mjx_biped import scenario as scenario_lib
    from mjx_biped.env import BipedEnv
    from mjx_biped.rollout import MujocoRunner

    over = {"friction": [0.6, 0.6], "mass_scale": [0.9, 1.1], "com_offset": 0.02, "kp_scale": [0.8, 1.2],
            "kd_scale": [0.8, 1.2], "damping_scale": [0.5, 2.0], "action_delay": [1, 1],
            "push_impulse": [25.0, 25.0], "push_interval_s": [0.5, 0.5]}  # fmt: skip
    fields = {k: tuple(v) if isinstance(v, list) else v for k, v in over.items()}
    cfg = dataclasses.replace(stiff_cfg.env, perturb=dataclasses.replace(stiff_cfg.env.perturb, **fields))
    _, _, ps = _draws(load_config("paper", [(f"env.perturb.{k}", v) for k, v in over.items()]), 1, seed=4)
    p = ps[0]
    env, runner = BipedEnv(cfg), MujocoRunner(cfg, policy=None)
    sc = scenario_lib.paper_scenario(cfg.scenario)
    state = env.reset(jax.random.PRNGKey(0), scenario=sc, perturbation=jax.tree.map(jnp.asarray, p))
    runner.reset(sc, np.random.default_rng(0), perturbation=p)
    runner.data.qpos[:] = np.asarray(state.pipeline_state.qpos)
    t = np.arange(40) * cfg.sim.control_dt
    actions = 0.2 * np.sin(2 * np.pi * 0.8 * t[:, None] + np.linspace(0, np.pi, 12)[None, :])

    def body(s, a):
        s = env.step(s, a)
        return s, s.pipeline_state.qpos

    qpos_m = np.asarray(jax.jit(lambda s, a: jax.lax.scan(body, s, a)[1])(state, jnp.asarray(actions, jnp.float32)))

    class SameUniforms:  # the push draws of the env's own key chain, handed to the C runner
        def __init__(self, rng):
            self.rng = rng

        def random(self, n):
            self.rng, k = jax.random.split(self.rng)
            return np.asarray(jax.random.uniform(k, (n,)), dtype=float)

    same, qpos_c, prev = SameUniforms(state.rng), [], np.zeros(12)
    for a in actions:
        applied = runner.disturb(a, same)
        runner.apply(applied, prev)
        prev = applied
        qpos_c.append(runner.data.qpos.copy())
    qpos_c = np.array(qpos_c)
    assert np.all(qpos_c[:, 2] > 0.7), "the robot must stay up for the comparison to mean something"
    drift = np.linalg.norm(qpos_m[:, 0:3] - qpos_c[:, 0:3], axis=-1)
    assert drift.max() < 0.05, f"base position diverged by {drift.max():.4f} m"
    assert np.abs(qpos_m[:, 7:] - qpos_c[:, 7:]).max() < 0.05
    # the push (at step 20) moved the base in both by far more than they differ
    moved = np.linalg.norm(qpos_c[-1, 0:2] - qpos_c[19, 0:2])
    assert moved > 5 * drift.max() and moved > 0.05, (moved, drift.max())


@pytest.mark.timeout(600)
def test_off_takes_none_of_the_perturbed_paths_and_nominal_values_change_nothing(monkeypatch):
    """A config without perturbations never calls a rule of mjx_biped.perturb in reset or step, so it is
    today's env (checked bit for bit against the commit before perturbations: 25 steps of smoke and navigate);
    the rules forced on at factors of 1, no delay, a push of 0 and noise of 0 step the same episode to float
    rounding (XLA compiles the perturbed model's fields as inputs, not constants)."""
    import jax
    import jax.numpy as jnp

    from mjx_biped.config import PerturbConfig
    from mjx_biped.env import BipedEnv

    cfg = load_config("smoke")
    acts = jnp.asarray(np.random.default_rng(0).uniform(-1, 1, (20, 12)), jnp.float32)

    def run(env):
        def body(s, a):
            s = env.step(s, a)
            return s, (s.obs, s.pipeline_state.qpos, s.reward)

        s0 = env.reset(jax.random.PRNGKey(3))
        return [np.asarray(x) for x in (s0.obs, *jax.jit(lambda s, a: jax.lax.scan(body, s, a)[1])(s0, acts))]

    def refuse(*_a, **_k):
        raise AssertionError("a config without perturbations called a perturbation rule")

    with monkeypatch.context() as m:
        for rule in ("draw", "model_fields", "delayed_action", "push_step", "noisy"):
            m.setattr(perturb, rule, refuse)
        plain = run(BipedEnv(cfg))
    for flag in ("model_on", "delay_on", "push_on", "noise_on", "on"):
        monkeypatch.setattr(PerturbConfig, flag, property(lambda self: True))
    forced = BipedEnv(cfg)
    assert forced.config.perturb.model_on and forced.config.perturb.push_on
    for a, b in zip(plain, run(forced)):
        np.testing.assert_allclose(a, b, atol=1e-4)


def test_every_physics_setting_is_a_valid_perturbation_of_one_quantity():
    from mjx_biped import robustness
    from mjx_biped.config import EnvConfig

    settings = robustness.physics_settings()
    assert settings[0].group == "nominal" and not robustness.perturbed(EnvConfig(), settings[0]).perturb.on
    for s in settings[1:]:
        pcfg = robustness.perturbed(EnvConfig(), s).perturb
        on = {"model": pcfg.model_on, "noise": pcfg.noise_on, "push": pcfg.push_on, "delay": pcfg.delay_on}
        if s.group == "middle":
            assert all(on.values())
        else:
            assert sum(on.values()) == 1, (s, on)
    groups = {s.group for s in settings}
    assert {"push side", "push front/back", "friction", "mass", "gains", "delay", "noise", "middle"} <= groups


def test_the_push_survived_by_half_is_read_off_between_the_points():
    from mjx_biped.robustness import push_survived_half

    def rows(*pts):
        return [{"group": "nominal", "value": 0.0, "survival_rate": 1.0}] + [
            {"group": "push side", "value": j, "survival_rate": y} for j, y in pts
        ]

    assert push_survived_half(rows((10, 0.9), (20, 0.3)), "push side") == pytest.approx(10 + 0.4 / 0.6 * 10)
    assert push_survived_half(rows((10, 0.9), (20, 0.6)), "push side") is None  # never below half
    assert push_survived_half(rows((10, 0.4)), "push side") == pytest.approx(0.5 / 0.6 * 10)
    low = [{"group": "nominal", "value": 0.0, "survival_rate": 0.2}]
    assert push_survived_half(low, "push side") == 0.0


def test_rollout_and_evaluate_judge_on_the_nominal_model_unless_asked():
    from mjx_biped.config import PerturbConfig, perturbed_env

    trained = load_config("navigate_robust").env
    assert perturbed_env(trained, []).perturb == PerturbConfig()
    assert perturbed_env(trained, ["training"]).perturb == trained.perturb
    one = perturbed_env(trained, ["push_impulse=[10,10]", "push_direction=side"]).perturb
    assert one == dataclasses.replace(PerturbConfig(), push_impulse=(10.0, 10.0), push_direction="side")
    both = perturbed_env(trained, ["training", "action_delay=[2,2]"]).perturb
    assert both == dataclasses.replace(trained.perturb, action_delay=(2, 2))
    with pytest.raises(ConfigError, match="perturb.action_delay: must be in"):
        perturbed_env(trained, ["action_delay=[0,5]"])
    with pytest.raises(ConfigError, match="perturb.wind: unknown key"):
        perturbed_env(trained, ["wind=3"])
