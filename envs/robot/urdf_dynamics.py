"""Inverse dynamics of a robot read from a URDF: Pinocchio's recursive Newton-Euler algorithm on the
URDF's own inertials, with the joints outside the planning group locked at their held values (no
PyBullet)."""

from __future__ import annotations

import numpy as np

GRAVITY = 9.81


def _model(robot):
    """(Pinocchio model, data, q indices of the group joints, the locked full configuration), cached
    on the robot."""
    cache = robot._dynamics_cache
    if "pinocchio" not in cache:
        import pinocchio

        full = pinocchio.buildModelFromXML(robot.tree.text)
        q0 = pinocchio.neutral(full)
        locked = []
        for name, value in robot.tree.held.items():
            jid = full.getJointId(name)
            q0[full.joints[jid].idx_q] = value
            locked.append(jid)
        model = pinocchio.buildReducedModel(full, locked, q0) if locked else full
        if model.nq != model.nv:
            raise ValueError(f"robot {robot.name!r}: inverse dynamics of continuous joints (two coordinates in Pinocchio) is not done")
        model.gravity.linear = np.array([0.0, 0.0, -GRAVITY])
        index = [model.joints[model.getJointId(name)].idx_v for name in robot.joint_names]
        cache["pinocchio"] = (model, model.createData(), np.array(index))
    return cache["pinocchio"]


def inverse_dynamics(robot, q, qd, qdd) -> np.ndarray:
    """Joint torques (N m, or N for a prismatic joint) for (N, n) or (n,) positions, velocities and
    accelerations of the group's joints, gravity 9.81 m/s^2 along -z."""
    import pinocchio

    model, data, index = _model(robot)
    q, qd, qdd = (np.asarray(x, dtype=float) for x in (q, qd, qdd))
    n = robot.dof
    if not (q.shape == qd.shape == qdd.shape) or q.shape[-1] != n or q.ndim > 2:
        raise ValueError(f"q, qd, qdd must all be ({n},) or (N, {n}); got {q.shape}, {qd.shape}, {qdd.shape}")
    rows = [x.reshape(-1, n) for x in (q, qd, qdd)]
    out = np.empty_like(rows[0])
    full = [np.zeros(model.nv) for _ in range(3)]
    for k in range(len(out)):
        for f, r in zip(full, rows):
            f[index] = r[k]
        out[k] = pinocchio.rnea(model, data, full[0], full[1], full[2])[index]
    return out.reshape(q.shape)
