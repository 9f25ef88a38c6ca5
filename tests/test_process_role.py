"""mjx_biped.process_role: what a process of a run does, chosen once (the job's own paths: test_multi_process)."""

import pytest

from mjx_biped import process_role, run_dir
from mjx_biped.config import ConfigError

pytestmark = pytest.mark.timeout(60)


def test_a_plain_process_is_alone_and_does_everything(tmp_path, paper_cfg):
    role = process_role.of_this_process()
    assert type(role) is process_role.Alone and role.prints and role.drop_calls and role.envs(8) == 8
    assert role.run_dir(tmp_path) == tmp_path and role.takes_stop(True) and not role.takes_stop(False)
    assert role.starting(lambda ts, where: (ts + 1, {**where, "loaded": True}), 1, {}) == (2, {"loaded": True})
    assert not role.stopped_elsewhere(True) and role.sizer(4, 30.0, fixed=False).seconds == 30.0
    with pytest.raises(ConfigError, match="--resume needs the run directory"):
        role.run_config(paper_cfg, None, resume=True)
    (tmp_path / run_dir.CHECKPOINTS).mkdir()
    with pytest.raises(ConfigError):  # a new run where another one is
        role.run_config(paper_cfg, tmp_path, resume=False)


def test_a_jobs_other_process_never_touches_the_run_directory(tmp_path, paper_cfg):
    member = process_role.JobMember(3)
    (tmp_path / run_dir.CHECKPOINTS).mkdir()  # a directory process 0 would refuse: not this one's business
    assert member.run_config(paper_cfg, tmp_path, resume=False) is paper_cfg
    assert member.lock(tmp_path, False, None) is None and member.run_dir(tmp_path) is None
    member.recheck(tmp_path, resume=False)

    def load(ts, where):
        raise AssertionError("only process 0 loads the starting state")

    assert member.starting(load, 1, {"start_step": 0}) == (1, {"start_step": 0})  # then process 0's (one process here)
    assert not member.prints and not member.drop_calls and member.takes_stop(False) and member.envs(8) == 24
    assert member.sizer(4, 30.0, fixed=False).seconds == 0 and "3 processes" in member.describe()
