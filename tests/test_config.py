import argparse
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import FIXED_DEST

from mjx_biped import ConfigError, load_config
from mjx_biped.config import Config, config_from_dict, config_to_dict, dump_config, parse_override

ROOT = Path(__file__).resolve().parent.parent


def test_paper_config_matches_spec():
    cfg = load_config("paper")
    assert cfg.name == "paper"
    assert cfg.env.episode_length == 400
    assert cfg.env.sim.control_dt == 0.025 and cfg.env.sim.substeps == 5
    assert cfg.env.sim.kp == (200, 200, 200, 250, 80, 80)
    assert cfg.env.sim.kd == (20, 20, 20, 25, 8, 8)
    assert cfg.env.reward.goal_weight == 0.95
    assert cfg.env.reward.obstacle_weight == -0.2
    assert cfg.env.reward.start_weight == -0.5
    assert cfg.ppo.policy_hidden == (256, 256) and cfg.ppo.activation == "relu"
    assert cfg.train.num_timesteps == 130_000_000 and cfg.population.members == 4  # the paper's 96 M, and more


@pytest.mark.parametrize("name", sorted(p.stem for p in (ROOT / "configs").glob("*.yaml")))
def test_every_config_roundtrips_through_dict_and_yaml(name):
    import yaml

    cfg = load_config(name)
    assert config_from_dict(config_to_dict(cfg)) == cfg
    assert config_from_dict(yaml.safe_load(dump_config(cfg))) == cfg


def test_overrides_parse_and_apply():
    assert parse_override("ppo.learning_rate=1e-4") == ("ppo.learning_rate", 1e-4)
    assert parse_override("env.sim.kp=[1,2,3,4,5,6]") == ("env.sim.kp", [1, 2, 3, 4, 5, 6])
    cfg = load_config("paper", ["ppo.learning_rate=1e-4", "env.obs_mode=relative"])
    assert cfg.ppo.learning_rate == 1e-4 and cfg.env.obs_mode == "relative"


@pytest.mark.parametrize(
    "override, field",
    [
        ("env.sim.physics_dt=-0.001", "env.sim.physics_dt"),
        ("env.sim.physics_dt=0.007", "env.sim.control_dt"),
        ("env.episode_length=0", "env.episode_length"),
        ("env.bogus=1", "env.bogus"),
        ("ppo.learning_rate=fast", "ppo.learning_rate"),
        ("env.obs_mode=camera", "env.obs_mode"),
        ("env.sim.kp=[1,2]", "env.sim.kp"),
        ("train.num_envs=3", "train.num_envs"),
        ("env.termination.self_collision=maybe", "env.termination.self_collision"),
        ("env.scenario.obstacle_count=[5,9]", "env.scenario.obstacle_count"),
        ("env.scenario.wall_probability=2", "env.scenario.wall_probability"),
        ("env.sim.impl=cuda", "env.sim.impl"),
        ("env.sim.naconmax=-1", "env.sim.naconmax"),
        ("ppo.policy_std_scale=0", "ppo.policy_std_scale"),
        ("env.reward.progress_forfeit=1.5", "env.reward.progress_forfeit"),
        ("env.reward.sideways_speed=0", "env.reward.sideways_speed"),
    ],
)
def test_bad_values_name_the_field(override, field):
    with pytest.raises(ConfigError) as e:
        load_config("paper", [override])
    assert e.value.field == field
    assert "\n" not in str(e.value)
    assert str(e.value).startswith(field + ":")


def test_unknown_config_name_and_bad_yaml(tmp_path):
    with pytest.raises(ConfigError, match="no config named"):
        load_config("nope")
    bad = tmp_path / "bad.yaml"
    bad.write_text("env: [1, 2\n")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_config(bad)
    unknown = tmp_path / "unknown.yaml"
    unknown.write_text("envv: {}\n")
    with pytest.raises(ConfigError, match="envv: unknown key"):
        load_config(unknown)


def test_defaults_pass_every_nested_section_s_rules(monkeypatch):
    """Building from the defaults' own dict checks each section's field rules; a failing one would raise."""
    import mjx_biped.config as c

    seen = []
    orig = c.check_rules
    monkeypatch.setattr(c, "check_rules", lambda obj: (seen.append(type(obj).__name__), orig(obj)))
    assert config_from_dict(config_to_dict(Config())) == Config()
    assert set(seen) == {"SimConfig", "ClockConfig", "RewardConfig", "ScenarioConfig", "TerminationConfig",
                         "EnvConfig", "PerturbConfig", "PPOConfig", "TrainConfig", "CurriculumConfig",
                         "PopulationConfig", "Config"}  # fmt: skip


def test_old_keys_of_stored_configs_still_load():
    """Checkpoints and shipped policies written before obstacle_count existed."""
    d = config_to_dict(load_config("random_relative"))
    scenario = d["env"]["scenario"]
    scenario.pop("obstacle_count")
    scenario["min_obstacles"] = 3
    d["env"]["termination"]["on_success"] = False
    assert config_from_dict(d).env.scenario.obstacle_count == (3, 4)
    d["env"]["termination"]["on_success"] = True
    with pytest.raises(ConfigError, match="on_success: is gone"):
        config_from_dict(d)


def test_curriculum_is_validated_stage_by_stage():
    ok = load_config("navigate")
    assert [st.name for st in ok.curriculum.stages][-1] == "the whole task"
    from mjx_biped.config import stage_env

    first = stage_env(ok.env, ok.curriculum, 0)
    assert first.scenario.start_heading_deg == 30.0 and first.scenario.obstacle_count == (0, 2)
    last = stage_env(ok.env, ok.curriculum, 2)
    assert last.scenario.start_heading_deg == 180.0 and last.scenario.radius_range == (0.08, 0.2)  # kept from stage 2
    bad = {
        "curriculum.stages[0].set.reward.goal_k": [{"set": {"reward.goal_k": -1.0}, "max_steps": 10}, {}],
        "curriculum.stages[0].set.sim.kp": [{"set": {"sim.kp": 1}, "max_steps": 10}, {}],
        "curriculum.stages[0]": [{"set": {"reward.goal_k": 0.5}}, {}],
        "curriculum.stages[0].success": [{"success": 0.5}, {}],
        "curriculum.stages[0].min_steps": [{"min_steps": 20, "max_steps": 10}, {}],
    }
    for field, stages in bad.items():
        with pytest.raises(ConfigError) as e:
            config_from_dict({"curriculum": {"stages": stages}})
        assert e.value.field == field, (field, str(e.value))


@pytest.mark.parametrize(
    "args, needle",
    [
        (["--set", "env.sim.physics_dt=-1"], "env.sim.physics_dt"),
        (["--num-envs", "3"], "train.num_envs"),
        (["--config", "does_not_exist"], "no config named"),
        (["--set", "nokey"], "override must look like"),
        (["--num-timesteps", "-5"], "train.num_timesteps"),
        (["--num-timesteps", "1.25"], "not a whole number"),
    ],
)
def test_cli_errors_are_one_line(args, needle, tmp_path):
    r = subprocess.run(
        [sys.executable, str(ROOT / "train.py"), "--output", str(tmp_path / "run"), *args],
        capture_output=True, text=True, timeout=120, cwd=tmp_path,
    )  # fmt: skip
    assert r.returncode == 2, r.stderr
    lines = [line for line in r.stderr.strip().splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error:") and needle in lines[0], r.stderr


def test_counts_take_scientific_notation():
    from mjx_biped.cli_common import whole_count

    assert whole_count("130e6") == 130_000_000 and whole_count("4096") == 4096 and whole_count("-5") == -5
    for bad in ("1.25", "lots", "1e-3"):
        with pytest.raises(argparse.ArgumentTypeError):
            whole_count(bad)


def test_cli_help_documents_flags():
    r = subprocess.run([sys.executable, str(ROOT / "train.py"), "--help"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0
    for flag in ("--config", "--num-envs", "--num-timesteps", "--seed", "--output", "--resume", "--set"):
        assert flag in r.stdout


def test_config_reference_page_matches_the_code(tmp_path, monkeypatch):
    """docs/configs.md is generated from the dataclasses; a field added without regenerating fails here."""
    import importlib.util

    from conftest import ROOT

    spec = importlib.util.spec_from_file_location("config_reference", ROOT / "scripts" / "config_reference.py")
    ref = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(ref)
    assert ref.main(["--check"]) == 0
    assert "`ppo.policy_std_scale`" in ref.render() and "`env.sim.physics_dt`" in ref.render()
    monkeypatch.setattr(ref, "OUT", tmp_path / "stale.md")
    (tmp_path / "stale.md").write_text(ref.render().replace("policy_std_scale", "policy_std"))
    assert ref.main(["--check"]) == 1


def _rule_fields(cls=Config, prefix=""):
    """(dotted name, default, rule) for every field that declares a rule, in every section."""
    import dataclasses
    import typing

    from mjx_biped.config_rules import rule_of

    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        if dataclasses.is_dataclass(hints[f.name]):
            yield from _rule_fields(hints[f.name], f"{prefix}{f.name}.")
        elif rule_of(f) is not None:
            yield f"{prefix}{f.name}", f.default, rule_of(f)


def _just_outside(rule, default):
    integer = isinstance(default[0] if isinstance(default, tuple) else default, int)
    for bound, step in (("gt", 0.0), ("ge", -1 if integer else -1e-3), ("lt", 0.0), ("le", 1 if integer else 1e-3)):
        if getattr(rule, bound) is not None:
            return getattr(rule, bound) + step
    return None


@pytest.mark.parametrize("name, default, rule", list(_rule_fields()), ids=lambda v: v if isinstance(v, str) else "")
def test_every_declared_rule_rejects_a_value_just_outside_it(name, default, rule):
    """Each field's bound, length and order are enforced where it is declared (the table is the code)."""
    bad = _just_outside(rule, default)
    values = []
    if bad is not None:
        values.append(tuple(bad for _ in default) if isinstance(default, tuple) else bad)
    if rule.length is not None:
        values.append(default[:-1])
    if rule.ordered:
        values.append((default[1] + 1, default[1]))
    assert values, f"{name}'s rule checks nothing"
    for value in values:
        with pytest.raises(ConfigError) as e:
            config_from_dict({}, [(name, list(value) if isinstance(value, tuple) else value)])
        assert e.value.field == name and "\n" not in str(e.value), (value, str(e.value))
    config_from_dict({}, [(name, list(default) if isinstance(default, tuple) else default)])  # the default passes


def test_a_config_extends_its_base_and_is_named_for_its_own_file(tmp_path, monkeypatch):
    import dataclasses

    robust, plain = load_config("navigate_robust"), load_config("navigate")
    assert robust.name == "navigate_robust" and robust.env.perturb.on and not plain.env.perturb.on
    same = dataclasses.replace(robust, name=plain.name, env=dataclasses.replace(robust.env, perturb=plain.env.perturb))
    assert same == plain  # everything else is navigate's, stage by stage
    (tmp_path / "a.yaml").write_text(f"base: {tmp_path / 'b.yaml'}\n")
    (tmp_path / "b.yaml").write_text(f"base: {tmp_path / 'a.yaml'}\n")
    with pytest.raises(ConfigError, match="in a circle"):
        load_config(tmp_path / "a.yaml")
    (tmp_path / "c.yaml").write_text("base: paper\nenv:\n  sim:\n    kp: [1, 2, 3, 4, 5, 6]\n")
    c = load_config(tmp_path / "c.yaml")
    assert c.name == "c" and c.env.sim.kp == (1, 2, 3, 4, 5, 6) and c.env.sim.kd == load_config("paper").env.sim.kd
    # a folder named like a config where the command runs (a run called paper) is not read as the config
    (tmp_path / "paper").mkdir()
    monkeypatch.chdir(tmp_path)
    assert load_config("paper") == load_config(ROOT / "configs" / "paper.yaml")
    assert load_config("c.yaml").env.sim.kp == (1, 2, 3, 4, 5, 6)
    (tmp_path / "d.yaml").mkdir()
    with pytest.raises(ConfigError, match="not found: d.yaml [(]it is a folder[)]"):
        load_config("d.yaml")


def test_a_jitter_that_can_cover_the_destination_is_refused_for_training_only():
    from mjx_biped.config import check_trainable

    check_trainable(load_config("paper", [*FIXED_DEST, "env.scenario.paper_jitter=0.3"]))  # 0.2 m from it at worst
    with pytest.raises(ConfigError, match=r"env.scenario.paper_jitter: \+-0.5 m can put obstacle 2 \(2.3, 0.5\) on the "
                                          r"destination"):  # fmt: skip
        check_trainable(load_config("paper", [*FIXED_DEST, "env.scenario.paper_jitter=0.5"]))
    staged = {"stages": [{"name": "a", "max_steps": 10}, {"name": "b", "set": {"scenario.paper_jitter": 1.6}}]}
    with pytest.raises(ConfigError, match=r"curriculum.stages\[1\].set.scenario.paper_jitter: .* on the destination"):
        check_trainable(config_from_dict(dict(config_to_dict(load_config("paper", FIXED_DEST)), curriculum=staged)))
    # a policy's stored config from before the rule (paper_jitter_252M trained at +-0.5 m) still loads
    assert load_config("paper", ["env.scenario.paper_jitter=0.5"]).env.scenario.paper_jitter == 0.5


def test_a_destination_move_that_puts_it_on_the_start_an_obstacle_or_out_of_reach_is_refused():
    from mjx_biped.config import check_trainable

    ok = ["env.scenario.goal_along=[-1.5,1.5]", "env.scenario.goal_side=0.75", "env.scenario.keep_clear=0.3"]
    check_trainable(load_config("paper", ok))  # the shipped variation: obstacles pushed clear of it
    cases = [
        (["env.scenario.goal_along=[-2.8,0]", "env.scenario.keep_clear=0.3"],
         r"env.scenario.goal_along: .* destination 0.00 m from the start, where the robot already stands"),
        (["env.scenario.goal_along=[0,2.5]", "env.scenario.keep_clear=0.3"],
         r"env.scenario.goal_along: .* destination 5.76 m from the start, beyond the 5.00 m a 10 s episode walks"),
        # without keep_clear the destination may land on obstacle 0 at (1.5, 0)
        (["env.scenario.goal_along=[-1.5,0]", "env.scenario.paper_jitter=0"],
         r"env.scenario.goal_along: \+-0 m with the destination moved by goal_along \[-1.5, 0.0\] .* obstacle 0 "
         r"\(1.5, 0\) on the destination"),
    ]  # fmt: skip
    for sets, match in cases:
        with pytest.raises(ConfigError, match=match):
            check_trainable(load_config("paper", [*FIXED_DEST, *sets]))
    # a shorter episode reaches less far: 8 s at 0.5 m/s
    with pytest.raises(ConfigError, match="goal_along: .* 4.85 m from the start, beyond the 4.00 m a 8 s episode"):
        check_trainable(load_config("paper", [*ok, "env.episode_length=320"]))
    with pytest.raises(ConfigError, match="goal_along"):
        load_config("paper", ["env.scenario.goal_along=[1,0]"])  # low <= high, at load
