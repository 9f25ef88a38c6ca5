"""The seed study's C-MuJoCo report (mjx_biped.study_report): every member's paths and how it fails."""

import json
import shutil

import numpy as np
import pytest
from conftest import ROOT

from mjx_biped import study_report
from mjx_biped.evaluate import heldout_layouts
from mjx_biped.rollout import EpisodeResult


def _ep(outcome, reached=False, final=1.0, length=3.0, end=(3.5, 1.0)):
    return EpisodeResult(outcome=outcome, reached=reached, time_to_reach_s=None, steps=400, final_distance=final,
                         min_clearance=0.2, path_length=length, path_xy=np.array([[0.0, 0.0], end]))  # fmt: skip


def test_failure_line_tells_each_way_of_failing_apart():
    eps = [_ep("success", True, 0.1), _ep("fall", length=1.2), _ep("fall", length=1.6), _ep("collision", length=2.5),
           _ep("timeout", False, 1.1, 5.0, (3.4, 1.2)), _ep("timeout", True, 0.34),
           _ep("timeout", False, 2.4, 0.6)]  # fmt: skip
    line = study_report.failure_line(eps)
    assert "fall 2 (median 1.4 m along its path)" in line
    assert "collision 1 (median 2.5 m" in line
    # of the two timeouts that never reached, the median walker: 2.8 m walked, 1.75 m out
    assert "timeout 2 never reached (walks: 2.8 m walked, ends 1.75 m from it" in line
    assert "timeout 1 reached and left (ends 0.34 m from it)" in line
    assert study_report.failure_line([_ep("success", True, 0.1)]) == "no failure"
    assert "stands" in study_report.failure_line([_ep("timeout", False, 2.4, 0.3)])


@pytest.mark.timeout(300)
def test_report_runs_every_member_of_a_study_in_c_mujoco(tmp_path):
    study = tmp_path / "study"
    for member in ("a/seed_0", "a/seed_1"):
        (study / member).mkdir(parents=True)
        shutil.copy(ROOT / "assets" / "policies" / "paper_scratch_83M.npz", study / member / "policy.npz")
    out = study_report.report(study, episodes=2, displacement=0.5, workers=2, say=lambda *a: None)
    assert [r["member"] for r in out["members"]] == ["a/seed_0", "a/seed_1"]
    saved = json.loads((study / "report.json").read_text())
    for row in saved["members"]:
        assert set(row["sets"]) == set(study_report.SETS) and "paths" not in row["sets"]["paper"]
        rates = row["sets"]["paper"]["rates"]
        assert abs(sum(rates[k] for k in ("success", "collision", "fall", "timeout")) - 1) < 1e-6
    # the same policy and episode noise: both members do the same thing
    assert out["members"][0]["sets"] == out["members"][1]["sets"]
    moved = [scen["obstacles_xy"] for scen in saved["members"][0]["sets"]["moved"]["layouts"]]
    assert np.allclose(np.abs(np.asarray(moved[0])[:, 0] - [1.5, 1.0, 2.3, 2.3]), 0.5)  # every obstacle 0.5 m in x
    assert (study / "paths.png").stat().st_size > 0 and "| a/seed_1 | moved |" in (study / "report.md").read_text()
    with pytest.raises(FileNotFoundError, match="no member policy"):
        study_report.members_of(tmp_path / "study" / "a" / "seed_0" / "none")


@pytest.mark.timeout(600)
def test_a_navigator_study_is_reported_on_its_own_held_out_and_turned_layouts(tmp_path):
    study = tmp_path / "nav"
    (study / "seed_0").mkdir(parents=True)
    shutil.copy(ROOT / "assets" / "policies" / "random_relative_wide_324M.npz", study / "seed_0" / "policy.npz")
    out = study_report.report(study, episodes=2, workers=1, say=lambda *a: None)
    sets = out["members"][0]["sets"]
    assert tuple(sets) == study_report.NAV_SETS
    held = heldout_layouts(4)
    assert len(held) >= 10 and sets["heldout"]["names"] == list(held)
    assert len(sets["heldout"]["outcomes"]) == len(held)  # 2 episodes asked: each held-out layout once
    assert len(sets["headings"]["outcomes"]) == study_report.HEADINGS and len(sets["own"]["outcomes"]) == 2
    yaws = {round(float(s.start_yaw), 3) for s in study_report.layouts(_nav_cfg(), "headings", 8, 0.0)}
    assert len(yaws) == study_report.HEADINGS
    assert (study / "paths.png").stat().st_size > 0 and "| seed_0 | heldout |" in (study / "report.md").read_text()


def _nav_cfg():
    from mjx_biped import load_config

    return load_config("navigate").env


def test_every_held_out_layout_blocks_or_tests_the_way_and_is_walkable():
    """The hand-made layouts load (the loader refuses unwalkable ones) and most make the way longer than the line."""
    from mjx_biped import shortest_path

    held = heldout_layouts(4)
    longer = 0
    for name, sc in held.items():
        length, _ = shortest_path.way(np.asarray(sc.start_xy, np.float64), sc, shortest_path.plan(sc))
        straight = float(np.linalg.norm(sc.goal_xy - sc.start_xy))
        assert 1.0 <= straight <= 4.0 and length < shortest_path.FAR, name  # the navigator's destination range
        longer += length > straight + 0.05
    assert longer >= len(held) - 2
