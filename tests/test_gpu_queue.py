"""The GPU queue (scripts/gpu_queue.txt): every line a mode that exists, arguments its script accepts and
configs and recipes that load. A typo found on the GPU costs minutes of a machine that comes rarely."""

import argparse
import importlib
import re
import shlex
import sys

import pytest
from conftest import ROOT

sys.path.insert(0, str(ROOT / "benchmarks"))

# queue mode -> the module whose main parses its arguments
MODES = {"bench": "env_step", "scaling": "train_scaling", "breakdown": "step_breakdown", "variants": "variants",
         "solver": "solver_budget", "trainbreak": "train_breakdown", "seeds": "seeds", "train": "mjx_biped.cli",
         "trainbg": "mjx_biped.cli", "hostsplit": "host_step_split"}  # fmt: skip


class _Parsed(Exception):
    """Raised by the patched parser with what it parsed: the run itself never starts."""


def _queue() -> list[list[str]]:
    """Each line's words, without its leading NAME=VALUE environment words."""
    lines = (ROOT / "scripts" / "gpu_queue.txt").read_text().splitlines()
    out = []
    for words in (shlex.split(ln) for ln in lines if ln.strip() and not ln.lstrip().startswith("#")):
        while words and re.fullmatch(r"[A-Z_][A-Z0-9_]*=\S*", words[0]):
            words = words[1:]
        out.append(words)
    return out


def _args_of(words: list[str]) -> list[str]:
    """The script's own arguments, as scripts/gpu_session.sh hands them on."""
    mode, rest = words[0], words[1:]
    if mode == "seeds":  # NAME SECS ARGS
        return ["--output", f"runs/{rest[0]}", "--time-limit", rest[1], *rest[2:]]
    if mode in ("train", "trainbg"):  # NAME SECS ARGS (SECS is the shell's timeout)
        return ["--output", f"runs/{rest[0]}", *rest[2:]]
    return rest


def _parsed(mode: str, argv: list[str], monkeypatch) -> argparse.Namespace:
    original = argparse.ArgumentParser.parse_args

    def parse_then_stop(self, args=None, namespace=None):
        raise _Parsed(original(self, args, namespace))

    monkeypatch.setattr(argparse.ArgumentParser, "parse_args", parse_then_stop)
    with pytest.raises(_Parsed) as got:
        importlib.import_module(MODES[mode]).main(argv)
    return got.value.args[0]


def test_the_queue_is_not_empty_and_every_line_starts_with_a_mode():
    queue = _queue()
    assert queue and all(line[0] in MODES for line in queue), [line[0] for line in queue]


@pytest.mark.timeout(120)
@pytest.mark.parametrize("words", _queue(), ids=lambda w: " ".join(w)[:60])
def test_each_line_parses_and_its_config_and_recipes_load(words, monkeypatch):
    from mjx_biped.config import load_config
    from mjx_biped.recipes import parse_recipe

    ns = _parsed(words[0], _args_of(words), monkeypatch)
    overrides = list(getattr(ns, "set", None) or [])
    cfg = load_config(ns.config, overrides)
    from mjx_biped.config import check_trainable
    from mjx_biped.culling import CullRule

    for text in getattr(ns, "recipe", None) or []:
        _, pairs = parse_recipe(text)
        check_trainable(load_config(ns.config, [*overrides, *pairs]))  # every key a field, every layout trainable
    if getattr(ns, "cull_at", None):
        CullRule(tuple(ns.cull_at), ns.cull_margin, ns.cull_keep, ns.cull_on)
    assert cfg.train.num_envs > 0


@pytest.mark.timeout(30)
def test_a_budget_shortens_a_run_to_fit_with_room_for_its_report_or_skips_it():
    import subprocess

    fn = re.search(r"^fit_secs\(\) \{.*?^\}", (ROOT / "scripts" / "gpu_session.sh").read_text(), re.S | re.M).group(0)

    def fit(deadline):
        env = f"GS_DEADLINE={deadline}; " if deadline is not None else ""
        script = f"{fn}\nSECONDS=0; {env}fit_secs 760 200 || echo skip"
        return subprocess.run(["bash", "-c", script], capture_output=True, text=True, timeout=20).stdout.strip()

    assert fit(None) == "760"  # no budget given: the line's own SECS
    assert fit(2000) == "760" and fit(400) == "200"  # 400 s left: 200 of them kept for the report and collect
    assert fit(250) == "skip"  # 50 s of training is not worth a start


def test_a_train_line_retries_on_impl_jax_after_an_early_failure_and_resumes_a_carried_run(tmp_path):
    """scripts/gpu_session.sh train with a stand-in python3 that logs its arguments and exits with $CODE."""
    import shutil
    import subprocess
    import tarfile

    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    fake = bin_dir / "python3"
    fake.write_text('#!/bin/bash\necho "$*" >> "$CALLS"\nmkdir -p runs/r\nexit "${CODE:-0}"\n')
    fake.chmod(0o755)

    def session(code: int, *args, mode="train"):
        calls = tmp_path / "calls.txt"
        calls.unlink(missing_ok=True)
        env = {"PATH": f"{bin_dir}:/usr/bin:/bin", "OUT": str(tmp_path / "out"), "CALLS": str(calls), "CODE": str(code)}
        (tmp_path / "out").mkdir(exist_ok=True)
        subprocess.run(["bash", str(ROOT / "scripts" / "gpu_session.sh"), mode, "r", "600", *args], cwd=tmp_path,
                       env=env, capture_output=True, text=True, timeout=60, check=True)  # fmt: skip
        return calls.read_text().splitlines()

    # a run that dies early (Warp untested on a new machine) runs again on impl=jax; a run that ends well does not
    first = "train.py --output runs/r --config paper"
    assert session(3, "--config", "paper") == [first, f"{first} --set env.sim.impl=jax"]
    assert session(0, "--config", "paper") == [first]
    # an earlier session's run carried as .in/r.tgz: on from its checkpoint, as it started
    (tmp_path / "runs" / "r").mkdir(parents=True, exist_ok=True)
    (tmp_path / "runs" / "r" / "config.yaml").write_text("name: paper\n")
    (tmp_path / ".in").mkdir()
    with tarfile.open(tmp_path / ".in" / "r.tgz", "w:gz") as tar:
        tar.add(tmp_path / "runs", arcname="runs")
    shutil.rmtree(tmp_path / "runs")
    assert session(0, "--config", "paper") == ["train.py --resume runs/r"]
    assert (tmp_path / "out" / "r.tgz").is_file()
    # a seed study likewise, once it has its plan (study.json)
    (tmp_path / "runs" / "r" / "study.json").write_text("{}")
    assert session(0, "--config", "paper", "--seeds", "0", mode="seeds") == [
        "benchmarks/seeds.py --time-limit 600 --resume runs/r"]  # fmt: skip


def test_a_run_too_large_to_come_back_whole_comes_back_without_its_checkpoints_and_resumes_from_both(tmp_path):
    """pack: over the limit a file may come back with (PACK_LIMIT here, 15 MiB on the device), the checkpoints go
    to NAME_ckpt.tgz; carried back as .in/, both are unpacked and the study resumes."""
    import os
    import shutil
    import subprocess
    import tarfile

    bin_dir, out = tmp_path / "bin", tmp_path / "out"
    bin_dir.mkdir()
    out.mkdir()
    # a stand-in for benchmarks/seeds.py: a study with its plan, a result and 2 MB of checkpoint
    (bin_dir / "python3").write_text('#!/bin/bash\n[ -f runs/s/checkpoints/1/state ] && echo had it >> "$CALLS"\n'
                                     'echo "$*" >> "$CALLS"\nmkdir -p runs/s/checkpoints/1\n'
                                     'echo {} > runs/s/study.json; echo row > runs/s/seeds.json\n'
                                     'head -c 2000000 /dev/urandom > runs/s/checkpoints/1/state\n')  # fmt: skip
    (bin_dir / "python3").chmod(0o755)
    calls = tmp_path / "calls.txt"
    env = {"PATH": f"{bin_dir}:/usr/bin:/bin", "OUT": str(out), "CALLS": str(calls), "PACK_LIMIT": "1000000"}

    def seeds():
        subprocess.run(["bash", str(ROOT / "scripts" / "gpu_session.sh"), "seeds", "s", "600", "--config", "paper"],
                       cwd=tmp_path, env={**os.environ, **env}, capture_output=True, text=True, timeout=60,
                       check=True)  # fmt: skip

    seeds()
    names = lambda p: sorted(m.name for m in tarfile.open(p).getmembers() if m.isfile())  # noqa: E731
    assert names(out / "s.tgz") == ["runs/s/seeds.json", "runs/s/study.json"]
    assert names(out / "s_ckpt.tgz") == ["runs/s/checkpoints/1/state"]
    # the next session: both carried back in .in/, the study resumes from its checkpoint
    shutil.rmtree(tmp_path / "runs")
    (tmp_path / ".in").mkdir()
    for f in ("s.tgz", "s_ckpt.tgz"):
        shutil.move(out / f, tmp_path / ".in" / f)
    calls.unlink()
    seeds()
    assert calls.read_text().splitlines() == ["had it", "benchmarks/seeds.py --time-limit 600 --resume runs/s"]
