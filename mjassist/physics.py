"""Stepping helpers shared by every module that runs the physics: settling and health checks."""

from __future__ import annotations

import mujoco
import numpy as np

from mjassist.errors import SceneError, SimulationError
from mjassist.gripper import GripperIndex

SETTLE_VEL_TOL = 5e-4  # m/s or rad/s: "at rest" for every prop dof
SETTLE_MIN_TIME_S = 0.5
SETTLE_CHECK_EVERY_S = 0.05
SETTLE_QUIET_CHECKS = 4  # consecutive quiet checks (0.2 s) before calling it settled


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


def settle(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    gripper: GripperIndex,
    body_ids: list[int],
    *,
    max_time_s: float = 10.0,
) -> float:
    """Step until the bodies' dofs are at rest; the gripper holds its controls. Returns time (s).

    At rest means |qvel| < SETTLE_VEL_TOL on every dof for SETTLE_QUIET_CHECKS checks in a row.
    Velocities are zeroed at the end so the settled state is exactly at rest.
    """
    dofs = body_dofs(model, body_ids)
    steps = max(1, round(SETTLE_CHECK_EVERY_S / model.opt.timestep))
    quiet = 0
    t0 = data.time
    while data.time - t0 < max_time_s:
        mujoco.mj_step(model, data, nstep=steps)
        check_health(model, data)
        moving = dofs.size and np.max(np.abs(data.qvel[dofs])) >= SETTLE_VEL_TOL
        quiet = 0 if moving else quiet + 1
        if quiet >= SETTLE_QUIET_CHECKS and data.time - t0 >= SETTLE_MIN_TIME_S:
            data.qvel[:] = 0.0
            mujoco.mj_forward(model, data)
            return float(data.time - t0)
    fastest = float(np.max(np.abs(data.qvel[dofs]))) if dofs.size else 0.0
    raise SceneError(
        f"objects did not come to rest within {max_time_s} s of simulated time "
        f"(fastest dof still at {fastest:.2e}); raise max_settle_time_s or use fewer objects"
    )


def check_rest_from_restart(
    model: mujoco.MjModel, data: mujoco.MjData, body_ids: list[int], *, seconds: float = 0.5
) -> None:
    """Restart a copy from ``data``'s state (as users do, with no solver warm start) and
    raise SceneError unless the bodies stay at rest (|qvel| < 2 x SETTLE_VEL_TOL) for ``seconds``.

    This rejects marginal balances that look still but topple once disturbed.
    """
    probe = mujoco.MjData(model)
    probe.qpos[:], probe.ctrl[:] = data.qpos, data.ctrl
    dofs = body_dofs(model, body_ids)
    steps = max(1, round(SETTLE_CHECK_EVERY_S / model.opt.timestep))
    for _ in range(max(1, round(seconds / SETTLE_CHECK_EVERY_S))):
        mujoco.mj_step(model, probe, nstep=steps)
        check_health(model, probe)
        fastest = float(np.max(np.abs(probe.qvel[dofs]))) if dofs.size else 0.0
        if fastest >= 2 * SETTLE_VEL_TOL:
            raise SceneError(f"objects start moving again ({fastest:.1e}) when restarted from rest")
