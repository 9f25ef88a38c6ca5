"""What the env reads from the physics after a control step, the same from either simulator.

Rewards, touches and the torque bookkeeping need a few quantities derived from the last substep:
MuJoCo's fields "after ``mj_step``", computed at the state its integration started from (touch
forces, the feet's positions and velocities, the head's position, actuator forces, the base's linear
acceleration, the poses of the capsules that touch detection checks). MJX data and a C ``MjData``
hold them as fields (:func:`of_data`). C MuJoCo's batched ``mujoco.rollout`` returns states and
sensor values only, so the model it steps (impl=c, :func:`mjx_biped.robot_model.build_model` with
``readouts=True``) carries a sensor for each (:func:`add_sensors`): frame sensors are MuJoCo's own
copies of those fields, evaluated at the same point of the step, and :func:`of_sensordata` reads
them back (the base's ``framelinacc`` is ``qacc[0:3]`` less gravity; equal to 1e-15). Sensors do not
act on the dynamics: the model steps exactly as the one MJX steps.

NumPy and MuJoCo only (no JAX): the plain-MuJoCo rollout reads the same way.
"""

from __future__ import annotations

import dataclasses
from typing import Any, NamedTuple

import mujoco
import numpy as np

PREFIX = "readout/"  # the sensors this module adds are named PREFIX + quantity + "/" + object


class Readout(NamedTuple):
    """The env's reads of one physics state (arrays; a JAX pytree as well)."""

    touch: Any  # (2,) touch sensor per foot, N (right, left)
    foot_pos: Any  # (2, 3) foot sites, world
    foot_vel: Any  # (2, 3) linear velocity of the foot sites, world
    head_xy: Any  # (2,) head site, world
    actuator_force: Any  # (nu,)
    base_acc: Any  # (3,) the free joint's linear acceleration (qacc[0:3])
    geom_pos: Any  # (G, 3) centres of ModelInfo.touch_geoms
    geom_axis: Any  # (G, 3) their z axes (a capsule's axis)


def of_data(data, info, xp=np) -> Readout:
    """The reads of an MJX ``Data`` (``xp=jnp``) or a C ``MjData`` after a step."""
    g = info.touch_geoms
    foot_pos = data.site_xpos[info.foot_sites]
    # world velocity of the foot sites from the bodies' com-based velocities
    cvel = data.cvel[info.foot_bodies]
    offset = foot_pos - data.subtree_com[info.pelvis_body]
    return Readout(
        touch=data.sensordata[info.touch_adr],
        foot_pos=foot_pos,
        foot_vel=cvel[:, 3:] + xp.cross(cvel[:, :3], offset),
        head_xy=data.site_xpos[info.head_site, 0:2],
        actuator_force=data.actuator_force,
        base_acc=data.qacc[0:3],
        geom_pos=data.geom_xpos[g],
        geom_axis=xp.reshape(data.geom_xmat[g], (-1, 3, 3))[:, :, 2],
    )


def add_sensors(spec: mujoco.MjSpec, sites: tuple[str, ...], vel_sites: tuple[str, ...], geoms: tuple[str, ...],
                base: str) -> None:  # fmt: skip
    """Sensors for :class:`Readout`: positions of ``sites``, velocities of ``vel_sites``, each actuator's
    force, position and z axis of ``geoms``, the linear acceleration of body ``base``'s frame."""
    S, Obj = mujoco.mjtSensor, mujoco.mjtObj
    spec.add_sensor(name=f"{PREFIX}acc/{base}", type=S.mjSENS_FRAMELINACC, objtype=Obj.mjOBJ_XBODY, objname=base)
    for s in sites:
        spec.add_sensor(name=f"{PREFIX}pos/{s}", type=S.mjSENS_FRAMEPOS, objtype=Obj.mjOBJ_SITE, objname=s)
    for s in vel_sites:
        spec.add_sensor(name=f"{PREFIX}vel/{s}", type=S.mjSENS_FRAMELINVEL, objtype=Obj.mjOBJ_SITE, objname=s)
    for a in spec.actuators:
        spec.add_sensor(name=f"{PREFIX}force/{a.name}", type=S.mjSENS_ACTUATORFRC, objtype=Obj.mjOBJ_ACTUATOR,
                        objname=a.name)  # fmt: skip
    for g in geoms:
        spec.add_sensor(name=f"{PREFIX}pos/{g}", type=S.mjSENS_FRAMEPOS, objtype=Obj.mjOBJ_GEOM, objname=g)
        spec.add_sensor(name=f"{PREFIX}axis/{g}", type=S.mjSENS_FRAMEZAXIS, objtype=Obj.mjOBJ_GEOM, objname=g)


@dataclasses.dataclass(frozen=True)
class SensorLayout:
    """Where each read lies in ``sensordata`` (index arrays shaped like the read)."""

    touch: np.ndarray
    foot_pos: np.ndarray
    foot_vel: np.ndarray
    head_xy: np.ndarray
    actuator_force: np.ndarray
    base_acc: np.ndarray
    geom_pos: np.ndarray
    geom_axis: np.ndarray
    gravity: np.ndarray  # (3,) framelinacc measures acceleration less gravity

    @staticmethod
    def of(model: mujoco.MjModel, info) -> SensorLayout:
        """The layout of a model built with ``readouts=True``; a one-line error names a missing sensor."""

        def adr(kind: str, name: str, width: int) -> np.ndarray:
            try:
                s = model.sensor(f"{PREFIX}{kind}/{name}")
            except KeyError:
                raise ValueError(f"no sensor {PREFIX}{kind}/{name} in the model: build it with readouts=True") from None
            return model.sensor_adr[s.id] + np.arange(width)

        site = lambda i: model.site(int(i)).name  # noqa: E731
        geom = lambda i: model.geom(int(i)).name  # noqa: E731
        return SensorLayout(
            touch=np.asarray(info.touch_adr),
            foot_pos=np.stack([adr("pos", site(s), 3) for s in info.foot_sites]),
            foot_vel=np.stack([adr("vel", site(s), 3) for s in info.foot_sites]),
            head_xy=adr("pos", site(info.head_site), 2),
            actuator_force=np.array([adr("force", model.actuator(i).name, 1)[0] for i in range(model.nu)]),
            base_acc=adr("acc", model.body(int(info.pelvis_body)).name, 3),
            geom_pos=np.stack([adr("pos", geom(g), 3) for g in info.touch_geoms]),
            geom_axis=np.stack([adr("axis", geom(g), 3) for g in info.touch_geoms]),
            gravity=np.array(model.opt.gravity),
        )


def of_sensordata(sensordata, layout: SensorLayout) -> Readout:
    """The reads from sensor values ``(..., nsensordata)`` of a model built with ``readouts=True``."""
    sd = sensordata
    return Readout(
        touch=sd[..., layout.touch],
        foot_pos=sd[..., layout.foot_pos],
        foot_vel=sd[..., layout.foot_vel],
        head_xy=sd[..., layout.head_xy],
        actuator_force=sd[..., layout.actuator_force],
        base_acc=sd[..., layout.base_acc] + layout.gravity,
        geom_pos=sd[..., layout.geom_pos],
        geom_axis=sd[..., layout.geom_axis],
    )
