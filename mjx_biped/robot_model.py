"""The JVRC-1 model: MJCF loading, per-config edits, and static indices.

Everything here is NumPy/MuJoCo only (no JAX), so the plain-MuJoCo rollout
shares it. :func:`build_model` returns the compiled ``mujoco.MjModel`` for a
config and :class:`ModelInfo`, the indices the env, rewards and rollout use.
"""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np

from mjx_biped import readout
from mjx_biped.resources import data_dir

SCENE_XML = data_dir("assets") / "scene.xml"

LEG_JOINTS = (
    "R_HIP_P", "R_HIP_R", "R_HIP_Y", "R_KNEE", "R_ANKLE_R", "R_ANKLE_P",
    "L_HIP_P", "L_HIP_R", "L_HIP_Y", "L_KNEE", "L_ANKLE_R", "L_ANKLE_P",
)  # fmt: skip
# half-sitting, degrees per leg: hip pitch, roll, yaw, knee, ankle roll, pitch
HALF_SITTING_DEG = (-30.0, 0.0, 0.0, 50.0, 0.0, -24.0)
FOOT_SITES = ("rf_force", "lf_force")  # right, left: the clock's order
FOOT_GEOMS = ("R_FOOT", "L_FOOT")
TOUCH_SENSORS = ("rf_touch", "lf_touch")
LEFT_LINKS = ("L_HIP_R_col", "L_THIGH_col", "L_SHANK_col")
RIGHT_LINKS = ("R_HIP_R_col", "R_THIGH_col", "R_SHANK_col")
OBSTACLE_CONTACT_GEOMS = (
    "L_THIGH_col", "L_SHANK_col", "L_FOOT_bumper", "R_THIGH_col", "R_SHANK_col", "R_FOOT_bumper",
)  # fmt: skip
OBSTACLE_PREFIX = "obstacle_"
PELVIS = "PELVIS_S"  # the base: the free joint's body
# inactive obstacle slots are parked here, far below the floor
PARKED_Z = -50.0


@dataclasses.dataclass(frozen=True)
class ModelInfo:
    """Static facts about a compiled model (plain ints and NumPy arrays)."""

    num_obstacles: int
    leg_qpos_adr: np.ndarray  # (12,)
    leg_qvel_adr: np.ndarray  # (12,)
    default_pose: np.ndarray  # (12,) half-sitting joint angles, rad
    init_qpos: np.ndarray  # (nq,) half-sitting, feet on the floor
    pelvis_body: int
    foot_sites: np.ndarray  # (2,) right, left
    foot_bodies: np.ndarray  # (2,)
    touch_adr: np.ndarray  # (2,) sensordata index per foot
    head_site: int
    obstacle_geoms: np.ndarray  # (N,)
    obstacle_mocap: np.ndarray  # (N,)
    goal_mocap: int
    self_pairs: frozenset  # {(geom_a, geom_b)} sorted pairs, leg crossing
    obstacle_pairs: frozenset  # {(geom_a, geom_b)} robot part vs obstacle
    robot_mass: float
    touch_geoms: np.ndarray  # (G,) sorted: every geom of a pair above (what mjx_biped.readout reads)
    self_touch_pairs: np.ndarray  # (P, 2) self_pairs as indices into touch_geoms
    obstacle_touch_pairs: np.ndarray  # (Q, 2) obstacle_pairs likewise


def _edit_obstacle_slots(spec: mujoco.MjSpec, count: int) -> None:
    """Make exactly ``count`` obstacle bodies, cloning the first one's geom."""
    existing = sorted(
        (b for b in spec.bodies if b.name.startswith(OBSTACLE_PREFIX)),
        key=lambda b: int(b.name[len(OBSTACLE_PREFIX) :]),
    )
    if not existing:
        raise ValueError(f"{SCENE_XML} has no obstacle bodies to clone")
    template = existing[0].first_geom()
    proto = dict(
        type=template.type,
        fromto=np.array(template.fromto),
        size=np.array(template.size),
        contype=template.contype,
        conaffinity=template.conaffinity,
        condim=template.condim,
        rgba=np.array(template.rgba),
    )
    for body in existing[count:]:
        spec.delete(body)
    for i in range(len(existing), count):
        body = spec.worldbody.add_body(name=f"{OBSTACLE_PREFIX}{i}", mocap=True, pos=[0.0, 0.0, PARKED_Z])
        body.add_geom(name=f"{OBSTACLE_PREFIX}{i}", **proto)


def build_model(env_cfg, readouts: bool = False) -> tuple[mujoco.MjModel, ModelInfo]:
    """Compile the scene for ``env_cfg`` (an :class:`~mjx_biped.config.EnvConfig`).

    ``readouts=True``: the model C MuJoCo steps (impl=c, the plain-MuJoCo rollout): with the sensors
    :mod:`mjx_biped.readout` reads and MuJoCo's automatic reset of a diverging state off (it must end the
    episode as a fall, as in MJX, not restart it behind our back). Its dynamics are the other's.
    """
    sim = env_cfg.sim
    spec = mujoco.MjSpec.from_file(str(SCENE_XML))
    _edit_obstacle_slots(spec, env_cfg.scenario.max_obstacles)
    if readouts:
        obstacles = tuple(f"{OBSTACLE_PREFIX}{i}" for i in range(env_cfg.scenario.max_obstacles))
        touched = sorted(set(LEFT_LINKS + RIGHT_LINKS + OBSTACLE_CONTACT_GEOMS + obstacles))
        readout.add_sensors(spec, FOOT_SITES + ("head",), FOOT_SITES, tuple(touched), PELVIS)
        spec.option.disableflags |= mujoco.mjtDisableBit.mjDSBL_AUTORESET
    spec.option.timestep = sim.physics_dt
    spec.option.iterations = sim.solver_iterations
    spec.option.ls_iterations = sim.ls_iterations
    spec.option.integrator = {
        "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
        "euler": mujoco.mjtIntegrator.mjINT_EULER,
    }[sim.integrator]
    model = spec.compile()

    kp = np.tile(np.asarray(sim.kp, dtype=float), 2)
    kd = np.tile(np.asarray(sim.kd, dtype=float), 2)
    act_joint = [model.joint(model.actuator_trnid[i, 0]).name for i in range(model.nu)]
    if tuple(act_joint) != LEG_JOINTS:
        raise ValueError(f"actuators must drive {LEG_JOINTS} in order, got {act_joint}")
    model.actuator_gainprm[:, 0] = kp
    model.actuator_biasprm[:, 0] = 0.0
    model.actuator_biasprm[:, 1] = -kp
    model.actuator_biasprm[:, 2] = -kd

    n_obs = env_cfg.scenario.max_obstacles
    obstacle_geoms = np.array([model.geom(f"{OBSTACLE_PREFIX}{i}").id for i in range(n_obs)], dtype=int)
    for g in obstacle_geoms:
        set_obstacle_radius(model, int(g), env_cfg.scenario.obstacle_radius)
    info = _model_info(model, obstacle_geoms)
    if env_cfg.termination.detection == "distance":
        # touches are measured, not simulated: the episode ends at the first one anyway
        for g in info.touch_geoms:
            model.geom_contype[g] = 0
            model.geom_conaffinity[g] = 0
    return model, info


# most contacts MuJoCo's (and MJX's) collision functions return per geom pair, by type pair
_G = mujoco.mjtGeom
MAX_PAIR_CONTACTS = {
    frozenset({_G.mjGEOM_PLANE, _G.mjGEOM_BOX}): 4,
    frozenset({_G.mjGEOM_PLANE, _G.mjGEOM_CAPSULE}): 2,
    frozenset({_G.mjGEOM_PLANE, _G.mjGEOM_SPHERE}): 1,
    frozenset({_G.mjGEOM_PLANE, _G.mjGEOM_CYLINDER}): 4,
    frozenset({_G.mjGEOM_CAPSULE}): 2,
    frozenset({_G.mjGEOM_CAPSULE, _G.mjGEOM_BOX}): 2,
    frozenset({_G.mjGEOM_CAPSULE, _G.mjGEOM_SPHERE}): 1,
    frozenset({_G.mjGEOM_SPHERE}): 1,
    frozenset({_G.mjGEOM_SPHERE, _G.mjGEOM_BOX}): 1,
    frozenset({_G.mjGEOM_BOX}): 8,
}
MAX_CONTACTS_OTHER = 50  # MuJoCo's mjMAXCONPAIR


def collision_pairs(model: mujoco.MjModel) -> list[tuple[int, int]]:
    """Geom pairs the collision pass can test: contype/conaffinity, body and parent filters, explicit pairs."""
    filter_parent = not model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_FILTERPARENT
    excluded = {int(s) for s in model.exclude_signature}
    pairs = set()
    for a in range(model.ngeom):
        for b in range(a + 1, model.ngeom):
            ba, bb = int(model.geom_bodyid[a]), int(model.geom_bodyid[b])
            if ba == bb:
                continue
            ct, ca = model.geom_contype, model.geom_conaffinity
            if not (ct[a] & ca[b] or ct[b] & ca[a]):
                continue
            pa, pb = int(model.body_weldid[model.body_parentid[ba]]), int(model.body_weldid[model.body_parentid[bb]])
            wa, wb = int(model.body_weldid[ba]), int(model.body_weldid[bb])
            if filter_parent and wa != 0 and wb != 0 and (pa == wb or pb == wa):
                continue
            if ((min(wa, wb) << 16) + max(wa, wb)) in excluded:
                continue
            pairs.add((a, b))
    pairs |= {tuple(sorted((int(g1), int(g2)))) for g1, g2 in zip(model.pair_geom1, model.pair_geom2)}
    return sorted(pairs)


def buffer_sizes(model: mujoco.MjModel) -> tuple[int, int]:
    """(contacts, constraint rows) one env can need at most: the Warp buffer sizes that cannot overflow.

    Rows: each contact's friction pyramid (1 row at condim 1, 2 (condim - 1) above; condim rows for
    elliptic cones), one per limited joint and per dof with friction loss, and the equality rows.
    """
    elliptic = model.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC
    contacts = rows = 0
    for a, b in collision_pairs(model):
        n = MAX_PAIR_CONTACTS.get(frozenset({model.geom_type[a], model.geom_type[b]}), MAX_CONTACTS_OTHER)
        condim = int(max(model.geom_condim[a], model.geom_condim[b]))
        contacts += n
        rows += n * (condim if elliptic or condim == 1 else 2 * (condim - 1))
    rows += int(np.sum(model.jnt_limited)) + int(np.sum(model.dof_frictionloss > 0))
    eq_rows = {mujoco.mjtEq.mjEQ_CONNECT: 3, mujoco.mjtEq.mjEQ_WELD: 6}
    rows += sum(eq_rows.get(int(t), 1) for t in model.eq_type)
    rows += int(np.sum(model.tendon_limited))
    return contacts, rows


def set_obstacle_radius(model: mujoco.MjModel, geom: int, radius: float) -> None:
    """Change a capsule obstacle's radius in place (and its bounding radius)."""
    half = model.geom_size[geom, 1]
    model.geom_size[geom, 0] = radius
    model.geom_rbound[geom] = radius + half


def _model_info(model: mujoco.MjModel, obstacle_geoms: np.ndarray) -> ModelInfo:
    jnt = [model.joint(n) for n in LEG_JOINTS]
    leg_qpos_adr = np.array([j.qposadr[0] for j in jnt])
    leg_qvel_adr = np.array([j.dofadr[0] for j in jnt])
    default_pose = np.deg2rad(np.tile(HALF_SITTING_DEG, 2))

    pelvis = model.body(PELVIS).id
    foot_sites = np.array([model.site(n).id for n in FOOT_SITES])
    touch_adr = np.array([model.sensor_adr[model.sensor(n).id] for n in TOUCH_SENSORS])

    def mocap(body_name: str) -> int:
        return int(model.body_mocapid[model.body(body_name).id])

    obstacle_mocap = np.array([mocap(model.geom(int(g)).name) for g in obstacle_geoms], dtype=int)

    def gid(name: str) -> int:
        return model.geom(name).id

    self_pairs = frozenset(tuple(sorted((gid(a), gid(b)))) for a in LEFT_LINKS for b in RIGHT_LINKS)
    obstacle_pairs = frozenset(tuple(sorted((gid(a), int(o)))) for a in OBSTACLE_CONTACT_GEOMS for o in obstacle_geoms)
    touch_geoms = np.array(sorted({g for pair in self_pairs | obstacle_pairs for g in pair}), dtype=int)
    local = lambda pairs: np.searchsorted(touch_geoms, np.array(sorted(pairs), dtype=int).reshape(-1, 2))  # noqa: E731

    # half-sitting with the lowest foot corner on the floor
    data = mujoco.MjData(model)
    qpos = model.qpos0.copy()
    qpos[leg_qpos_adr] = default_pose
    data.qpos[:] = qpos
    mujoco.mj_kinematics(model, data)
    lowest = min(_box_bottom(model, data, gid(g)) for g in FOOT_GEOMS)
    qpos[2] -= lowest

    return ModelInfo(
        num_obstacles=len(obstacle_geoms),
        leg_qpos_adr=leg_qpos_adr,
        leg_qvel_adr=leg_qvel_adr,
        default_pose=default_pose,
        init_qpos=qpos,
        pelvis_body=pelvis,
        foot_sites=foot_sites,
        foot_bodies=np.array([model.site_bodyid[s] for s in foot_sites]),
        touch_adr=touch_adr,
        head_site=model.site("head").id,
        obstacle_geoms=obstacle_geoms,
        obstacle_mocap=obstacle_mocap,
        goal_mocap=mocap("destination"),
        self_pairs=self_pairs,
        obstacle_pairs=obstacle_pairs,
        robot_mass=float(model.body_subtreemass[pelvis]),
        touch_geoms=touch_geoms,
        self_touch_pairs=local(self_pairs),
        obstacle_touch_pairs=local(obstacle_pairs),
    )


def _box_bottom(model: mujoco.MjModel, data: mujoco.MjData, geom: int) -> float:
    rot = data.geom_xmat[geom].reshape(3, 3)
    size = model.geom_size[geom]
    corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * size
    return float((data.geom_xpos[geom] + corners @ rot.T)[:, 2].min())
