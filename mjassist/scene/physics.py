"""Stepping helpers shared by every module that runs the physics: settling and health checks."""

from __future__ import annotations

import contextlib
import logging
from collections.abc import Iterator

import mujoco
import numpy as np
from numpy.typing import NDArray

from mjassist.errors import SceneError, SimulationError

log = logging.getLogger(__name__)

SETTLE_VEL_TOL = 5e-4  # m/s or rad/s: "at rest" for every prop dof
SETTLE_MIN_TIME_S = 0.5
SETTLE_CHECK_EVERY_S = 0.05
SETTLE_QUIET_CHECKS = 4  # consecutive quiet checks (0.2 s) before calling it settled
SETTLE_ADVICE = "raise max_settle_time_s or use fewer objects"


@contextlib.contextmanager
def full_dynamics(model: mujoco.MjModel) -> Iterator[None]:
    """Within the block, step ``model`` with MuJoCo's sleeping off, and restore its flags after.

    Sleeping freezes a tree slower than ``opt.sleep_tolerance`` for a few steps. That is right
    for a scene known to be at rest, but it would let settling and the restart check below pass a
    prop that is still creeping or just starting to topple, so those run every body awake.
    """
    flags = model.opt.enableflags
    model.opt.enableflags = flags & ~int(mujoco.mjtEnableBit.mjENBL_SLEEP)
    try:
        yield
    finally:
        model.opt.enableflags = flags


class NotSettledError(SceneError):
    """Bodies did not come to rest, or moved again when restarted from rest.

    The facts travel with it so that callers can give advice that fits their scene:
    ``body_id`` is the fastest-moving body, ``speed`` the largest |qvel| of its dofs (m/s or
    rad/s), ``xpos`` (3,) its world position then (m), ``time_s`` how long it was simulated and
    ``restarted`` whether it moved again only after a restart from rest.
    """

    def __init__(
        self,
        message: str,
        *,
        body_id: int,
        speed: float,
        xpos: NDArray[np.float64],
        time_s: float,
        restarted: bool,
    ) -> None:
        super().__init__(message)
        self.body_id = body_id
        self.speed = speed
        self.xpos = xpos
        self.time_s = time_s
        self.restarted = restarted


def check_health(model: mujoco.MjModel, data: mujoco.MjData) -> None:
    """Raise SimulationError on non-finite state or any MuJoCo warning so far."""
    if not (np.all(np.isfinite(data.qpos)) and np.all(np.isfinite(data.qvel))):
        raise SimulationError(f"physics diverged at t = {data.time:.3f} s (non-finite state)")
    for i in range(int(mujoco.mjtWarning.mjNWARNING)):
        if data.warning[i].number > 0:
            name = mujoco.mjtWarning(i).name
            raise SimulationError(f"MuJoCo warning {name} at t = {data.time:.3f} s")


def body_dofs(model: mujoco.MjModel, body_ids: list[int]) -> np.ndarray:
    """Indices of the dofs of the joints on ``body_ids``."""
    return np.flatnonzero(np.isin(model.dof_bodyid, body_ids))


def fastest_body(model: mujoco.MjModel, data: mujoco.MjData, dofs: np.ndarray) -> tuple[int, float]:
    """The body of the fastest of ``dofs`` (largest |qvel|) and that speed; (-1, 0) if none."""
    if not dofs.size:
        return -1, 0.0
    i = int(dofs[np.argmax(np.abs(data.qvel[dofs]))])
    return int(model.dof_bodyid[i]), float(abs(data.qvel[i]))


def _not_settled(
    model: mujoco.MjModel, data: mujoco.MjData, dofs: np.ndarray, what: str, time_s: float, restarted: bool
) -> NotSettledError:
    body, speed = fastest_body(model, data, dofs)
    name = model.body(body).name if body >= 0 else "(none)"
    xpos = data.xpos[body].copy() if body >= 0 else np.zeros(3)
    return NotSettledError(
        f"{what} (fastest: body {name!r}, a dof still at {speed:.2e} m/s or rad/s)"
        + ("; it balances marginally" if restarted else f"; {SETTLE_ADVICE}"),
        body_id=body,
        speed=speed,
        xpos=xpos,
        time_s=time_s,
        restarted=restarted,
    )


def settle(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    body_ids: list[int],
    *,
    max_time_s: float = 10.0,
) -> float:
    """Step until the bodies' dofs are at rest; the gripper (and any mocap
    target) holds its controls. Returns time (s).

    At rest means |qvel| < SETTLE_VEL_TOL on every dof for SETTLE_QUIET_CHECKS checks in a row.
    Velocities are zeroed at the end so the settled state is exactly at rest. Raises
    NotSettledError, naming the fastest-moving body, if that takes longer than ``max_time_s``.
    """
    dofs = body_dofs(model, body_ids)
    steps = max(1, round(SETTLE_CHECK_EVERY_S / model.opt.timestep))
    quiet = 0
    t0 = data.time
    with full_dynamics(model):
        while data.time - t0 < max_time_s:
            mujoco.mj_step(model, data, nstep=steps)
            check_health(model, data)
            moving = dofs.size and np.max(np.abs(data.qvel[dofs])) >= SETTLE_VEL_TOL
            quiet = 0 if moving else quiet + 1
            if quiet >= SETTLE_QUIET_CHECKS and data.time - t0 >= SETTLE_MIN_TIME_S:
                data.qvel[:] = 0.0
                mujoco.mj_forward(model, data)
                return float(data.time - t0)
    raise _not_settled(
        model,
        data,
        dofs,
        f"objects did not come to rest within {max_time_s} s of simulated time",
        float(data.time - t0),
        restarted=False,
    )


def check_rest_from_restart(
    model: mujoco.MjModel, data: mujoco.MjData, body_ids: list[int], *, seconds: float = 0.5
) -> None:
    """Restart a copy from ``data``'s state (as users do, with no solver warm start) and raise
    NotSettledError unless the bodies stay at rest (|qvel| < 2 x SETTLE_VEL_TOL) for ``seconds``.

    This rejects marginal balances that look still but topple once disturbed.
    """
    probe = mujoco.MjData(model)
    probe.qpos[:], probe.ctrl[:] = data.qpos, data.ctrl
    dofs = body_dofs(model, body_ids)
    steps = max(1, round(SETTLE_CHECK_EVERY_S / model.opt.timestep))
    with full_dynamics(model):
        for _ in range(max(1, round(seconds / SETTLE_CHECK_EVERY_S))):
            mujoco.mj_step(model, probe, nstep=steps)
            check_health(model, probe)
            if fastest_body(model, probe, dofs)[1] >= 2 * SETTLE_VEL_TOL:
                raise _not_settled(
                    model,
                    probe,
                    dofs,
                    "objects start moving again when restarted from rest",
                    float(probe.time),
                    restarted=True,
                )


def settle_into_home_key(
    model: mujoco.MjModel,
    spec: mujoco.MjSpec,
    data: mujoco.MjData,
    names: list[str],
    source: str,
    max_time_s: float,
) -> tuple[float, list[int], NDArray[np.int64]]:
    """Settle the object bodies ``names`` (``settle``, then ``check_rest_from_restart``), write
    the settled state (with any mocap target's) into the spec's first key (``home``, added if
    missing) and map geoms to objects. Returns (settle time s, object body ids, (ngeom,) object
    id per geom, -1 for none): the part of building a scene both worlds share."""
    body_ids = [model.body(n).id for n in names]
    t = settle(model, data, body_ids, max_time_s=max_time_s)
    check_rest_from_restart(model, data, body_ids)
    log.info("scene %s settled after %.2f s of simulated time", source, t)
    data.time = 0.0
    key = spec.keys[0] if spec.keys else spec.add_key(name="home")
    key.qpos = data.qpos.tolist()
    key.qvel = data.qvel.tolist()
    key.ctrl = data.ctrl.tolist()
    if model.nmocap:
        key.mpos = data.mocap_pos.ravel().tolist()
        key.mquat = data.mocap_quat.ravel().tolist()
    # Objects are top-level bodies, so a geom belongs to the object that is its body's root.
    geom_object = np.full(model.ngeom, -1, dtype=np.int64)
    geom_root = model.body_rootid[model.geom_bodyid]
    for i, b in enumerate(body_ids):
        geom_object[geom_root == b] = i
    return t, body_ids, geom_object
