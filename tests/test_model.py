"""The authored MJCF: figures, primitives, standing, contacts in MJX and C MuJoCo."""

import mujoco
import numpy as np
import pytest

from mjx_biped import contacts
from mjx_biped.robot_model import LEG_JOINTS, build_model

REFERENCE_MASS = 62.4  # sum of the JVRC-1 description's 45 link masses


def test_mass_joints_and_primitives(paper_cfg):
    model, info = build_model(paper_cfg.env)
    assert abs(info.robot_mass - REFERENCE_MASS) / REFERENCE_MASS < 0.01
    assert model.nu == 12 and model.njnt == 13  # free joint + 12 leg joints
    assert tuple(model.joint(i).name for i in range(1, 13)) == LEG_JOINTS
    assert model.nmesh == 0
    assert all(t != mujoco.mjtGeom.mjGEOM_MESH for t in model.geom_type)
    np.testing.assert_allclose(model.dof_damping[6:], 0.2)
    np.testing.assert_allclose(model.opt.timestep, paper_cfg.env.sim.physics_dt)
    kp = np.tile(paper_cfg.env.sim.kp, 2)
    np.testing.assert_allclose(model.actuator_gainprm[:, 0], kp)
    np.testing.assert_allclose(model.actuator_biasprm[:, 1], -kp)


def test_obstacle_slot_count_follows_config(paper_cfg):
    from mjx_biped import load_config

    for n in (0, 2, 6):
        cfg = load_config("paper", ["env.scenario.kind=random", f"env.scenario.max_obstacles={n}"])
        model, info = build_model(cfg.env)
        assert info.num_obstacles == n == model.nmocap - 1


def test_half_sitting_feet_on_floor(paper_cfg):
    model, info = build_model(paper_cfg.env)
    assert info.init_qpos[2] == pytest.approx(0.81, abs=0.01)
    np.testing.assert_allclose(np.rad2deg(info.default_pose[:6]), [-30, 0, 0, 50, 0, -24])


def test_stands_two_seconds_in_c_mujoco(stiff_cfg):
    model, info = build_model(stiff_cfg.env)
    d = mujoco.MjData(model)
    d.qpos[:] = info.init_qpos
    d.ctrl[:] = info.default_pose
    zs = []
    for _ in range(int(2.0 / model.opt.timestep)):
        mujoco.mj_step(model, d)
        zs.append(d.qpos[2])
    assert np.all(np.isfinite(d.qpos))
    assert min(zs) > 0.75
    assert d.qpos[3] > 0.99  # still upright


def test_low_gains_alone_do_not_hold_the_pose(paper_cfg):
    """The SPEC's low gains need the policy's offsets: alone the robot sinks (documented in the README)."""
    model, info = build_model(paper_cfg.env)
    d = mujoco.MjData(model)
    d.qpos[:] = info.init_qpos
    d.ctrl[:] = info.default_pose
    for _ in range(int(1.5 / model.opt.timestep)):
        mujoco.mj_step(model, d)
    assert d.qpos[2] < 0.6  # the env's fall height


def test_stands_two_seconds_in_mjx(stiff_cfg):
    import jax
    import jax.numpy as jnp
    from mujoco import mjx

    model, info = build_model(stiff_cfg.env)
    m = mjx.put_model(model)
    d = mjx.make_data(model).replace(qpos=jnp.asarray(info.init_qpos), ctrl=jnp.asarray(info.default_pose))
    n = int(2.0 / model.opt.timestep)

    def run(d):
        def body(d, _):
            d = mjx.step(m, d)
            return d, d.qpos[2]

        return jax.lax.scan(body, d, None, length=n)

    d, zs = jax.jit(run)(d)
    assert np.all(np.isfinite(np.asarray(d.qpos)))
    assert float(zs.min()) > 0.75
    assert float(d.qpos[3]) > 0.99


def _crossed_legs_qpos(info):
    q = info.init_qpos.copy()
    roll = {"R_HIP_R": 0.349, "L_HIP_R": -0.349}
    for name, v in roll.items():
        q[info.leg_qpos_adr[LEG_JOINTS.index(name)]] = v
    return q


def test_touches_agree_with_c_mujoco_contact_pairs():
    """With the leg pairs in the physics (detection: contacts), MuJoCo's own contact list and our capsule
    distances see the same touches: none standing, legs crossed, an obstacle on the right shin."""
    from mjx_biped import load_config

    model, info = build_model(load_config("paper", [("env.termination.detection", "contacts")]).env)
    d = mujoco.MjData(model)

    def both():
        mujoco.mj_forward(model, d)
        pairs = {tuple(sorted(map(int, c.geom))) for c in d.contact[: d.ncon] if c.dist < 0}
        mujoco_hits = (bool(pairs & info.self_pairs), bool(pairs & info.obstacle_pairs))
        ours = contacts.touches(d.geom_xpos, contacts.z_axes(d.geom_xmat), model.geom_size[:, 0], model.geom_size[:, 1],
                                info.self_pairs, info.obstacle_pairs)  # fmt: skip
        assert tuple(bool(h) for h in ours) == mujoco_hits
        return mujoco_hits

    d.qpos[:] = info.init_qpos
    assert both() == (False, False)
    d.qpos[:] = _crossed_legs_qpos(info)
    assert both() == (True, False)
    d.qpos[:] = info.init_qpos
    d.mocap_pos[info.obstacle_mocap[0]] = [0.05, -0.096, 0.0]
    assert both() == (False, True)
