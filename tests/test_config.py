import subprocess
import sys
from pathlib import Path

import pytest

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
    assert cfg.train.num_timesteps == 96_000_000


def test_roundtrip_dict_and_yaml():
    cfg = load_config("paper")
    again = config_from_dict(config_to_dict(cfg))
    assert again == cfg
    import yaml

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
        ("env.scenario.min_obstacles=9", "env.scenario.min_obstacles"),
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


def test_defaults_are_valid():
    Config().validate()


@pytest.mark.parametrize(
    "args, needle",
    [
        (["--set", "env.sim.physics_dt=-1"], "env.sim.physics_dt"),
        (["--num-envs", "3"], "train.num_envs"),
        (["--config", "does_not_exist"], "no config named"),
        (["--set", "nokey"], "override must look like"),
        (["--num-timesteps", "-5"], "train.num_timesteps"),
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


def test_cli_help_documents_flags():
    r = subprocess.run([sys.executable, str(ROOT / "train.py"), "--help"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0
    for flag in ("--config", "--num-envs", "--num-timesteps", "--seed", "--output", "--resume", "--set"):
        assert flag in r.stdout
