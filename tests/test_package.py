"""The library as another project would use it: a built wheel, installed away from the checkout."""

import os
import subprocess
import sys
import textwrap

import pytest
from conftest import ROOT


@pytest.mark.timeout(900)
def test_wheel_installs_and_trains_and_rolls_out_away_from_the_checkout(tmp_path):
    dist, site, work = tmp_path / "dist", tmp_path / "site", tmp_path / "work"
    work.mkdir()
    r = subprocess.run([sys.executable, "-m", "pip", "wheel", str(ROOT), "--no-deps", "-w", str(dist), "-q"],
                       capture_output=True, text=True, timeout=600)  # fmt: skip
    assert r.returncode == 0, r.stderr[-2000:]
    (wheel,) = dist.glob("mjx_biped-*.whl")
    r = subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "-q", "--target", str(site), str(wheel)],
                       capture_output=True, text=True, timeout=300)  # fmt: skip
    assert r.returncode == 0, r.stderr[-2000:]
    env = {**os.environ, "PYTHONPATH": str(site), "JAX_PLATFORMS": "cpu"}
    code = textwrap.dedent(
        """
        import sys, mjx_biped
        from mjx_biped import load_config
        from mjx_biped.resources import data_dir
        from pathlib import Path
        assert Path(mjx_biped.__file__).is_relative_to(sys.argv[1]), mjx_biped.__file__  # the wheel, not the checkout
        assert data_dir("configs").is_relative_to(mjx_biped.__path__[0]), data_dir("configs")
        print(load_config("paper").name, load_config("navigate").curriculum.stages[-1].name)
        """
    )
    r = subprocess.run([sys.executable, "-c", code, str(site)], capture_output=True, text=True, timeout=120, env=env,
                       cwd=work)  # fmt: skip
    assert r.returncode == 0 and "paper the whole task" in r.stdout, r.stderr[-2000:]
    # conftest.TINY's env: the compiled programs may come from the session's cache (its key has no source paths)
    tiny = ["--set", "train.num_timesteps=640", "--set", "train.log_every_steps=640", "--set", "env.episode_length=40"]
    train = [sys.executable, "-m", "mjx_biped.cli", "--config", "smoke", "--output", "run", *tiny]
    r = subprocess.run(train, capture_output=True, text=True, timeout=600, env=env, cwd=work)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    assert "Failed to import" not in r.stdout + r.stderr, "MJX's warp import prints reach the user"
    assert (work / "run" / "policy.npz").is_file()
    roll = [sys.executable, "-m", "mjx_biped.rollout", "--policy", "run/policy.npz", "--episodes", "1"]
    r = subprocess.run(roll, capture_output=True, text=True, timeout=300, env=env, cwd=work)
    assert r.returncode == 0 and "episode 0:" in r.stdout, r.stderr[-2000:]
    shipped = [sys.executable, "-c", "from mjx_biped.resources import data_dir; "
               "print(sorted(p.name for p in (data_dir('assets') / 'policies').glob('*.npz')))"]  # fmt: skip
    r = subprocess.run(shipped, capture_output=True, text=True, timeout=60, env=env, cwd=work)
    assert r.returncode == 0 and ".npz" in r.stdout, r.stderr


def test_console_scripts_are_declared():
    import tomllib

    scripts = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["scripts"]
    assert set(scripts) == {"mjx-biped-train", "mjx-biped-rollout", "mjx-biped-evaluate", "mjx-biped-export"}
    for target in scripts.values():
        module, func = target.split(":")
        mod = __import__(module, fromlist=[func])
        assert callable(getattr(mod, func))


def _package_imports() -> dict[str, set[str]]:
    """Module -> the package modules it imports anywhere in its body (lazy imports in functions included)."""
    import ast

    pkg = ROOT / "mjx_biped"
    names = {p.stem for p in pkg.glob("*.py")}
    graph = {}
    for path in pkg.glob("*.py"):
        deps = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("mjx_biped"):
                tail = node.module.split(".")[1:]
                deps |= {tail[0]} if tail else {a.name for a in node.names if a.name in names}
            elif isinstance(node, ast.Import):
                deps |= {a.name.split(".")[1] for a in node.names if a.name.startswith("mjx_biped.")}
        graph[path.stem] = deps - {path.stem, "__init__"}
    return graph


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    state: dict[str, int] = {}  # 1 on the path, 2 done

    def visit(n, path):
        state[n] = 1
        for m in sorted(graph.get(n, ())):
            if state.get(m) == 1:
                return path[path.index(m) :] + [m] if m in path else [n, m]
            if m not in state and (found := visit(m, path + [m])):
                return found
        state[n] = 2
        return None

    for n in sorted(graph):
        if n not in state and (found := visit(n, [n])):
            return found
    return None


def test_no_import_circles_in_the_package():
    graph = _package_imports()
    assert {"training", "export", "cli", "rollout", "video"} <= set(graph)
    assert _cycle(graph) is None, " -> ".join(_cycle(graph))
    # the check itself finds a circle when there is one
    assert _cycle({**graph, "video": graph["video"] | {"rollout"}}) is not None
