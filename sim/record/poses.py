"""The arm's and tool's bodies as the logs name and pose them: frame names, the kinematic tree, world
and parent-relative poses from joint positions (quaternions wxyz)."""

from __future__ import annotations

import threading

import mujoco
import numpy as np

from iiwa_wipe.rotations import quat_conjugate, quat_multiply


def frame_id(body_name: str) -> str:
    """A body's frame name in /tf and /scene: dm_control names an attachment's root body with a trailing
    '/' ('<robot>/', '<robot>/tool/'); the frame drops it, and the world body is 'world'."""
    return body_name.rstrip("/") or "world"


def robot_bodies(scene) -> list[int]:
    """The ids of the robot's and tool's bodies (named with the robot's prefix), in model order."""
    m, pre = scene.model, scene.robot.prefix
    return [b for b in range(1, m.nbody) if mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, b).startswith(pre)]


def body_tree(scene) -> tuple[list[str], list[str], np.ndarray]:
    """The robot's and tool's bodies (robot_bodies, same order) as a tree: their frame names, each one's
    parent frame ('world' for the root) and the parent's index among them (-1: the world)."""
    m = scene.model
    bodies = robot_bodies(scene)
    index = {b: i for i, b in enumerate(bodies)}
    names = [frame_id(mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, b)) for b in bodies]
    parent_index = np.array([index.get(int(m.body_parentid[b]), -1) for b in bodies])
    parents = ["world" if p < 0 else names[p] for p in parent_index]
    return names, parents, parent_index


def relative_poses(pos: np.ndarray, quat: np.ndarray, parent_index: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World poses (K, B, 3) and unit wxyz (K, B, 4) to poses in each body's parent frame (a root's: the
    world's): p_rel = R_parent^T (p - p_parent), q_rel = q_parent^-1 q."""
    rel_pos, rel_quat = pos.copy(), quat.copy()
    child = np.flatnonzero(parent_index >= 0)
    if child.size:
        parent = parent_index[child]
        inv = quat_conjugate(quat[:, parent])
        d = pos[:, child] - pos[:, parent]
        pure = np.concatenate([np.zeros(d.shape[:-1] + (1,)), d], axis=-1)  # d as a quaternion (0, d)
        rel_pos[:, child] = quat_multiply(quat_multiply(inv, pure), quat[:, parent])[..., 1:]
        rel_quat[:, child] = quat_multiply(inv, quat[:, child])
    return rel_pos, rel_quat


_KINEMATICS = threading.local()  # this thread's MjData for body_poses, by model (`_kinematics_data`)


def _kinematics_data(m: mujoco.MjModel) -> mujoco.MjData:
    """An MjData of `m` for body_poses' kinematics, made once a model and thread (a fresh one costs
    0.4 ms a trial's file): it writes only the arm's joint positions, and every other position keeps
    its model default, so each call computes what a fresh MjData would. The last few models are kept,
    each with its data (the trial's scenes are cached as many, sim/trial/build.py SCENE_CACHE)."""
    cache = getattr(_KINEMATICS, "data", None)
    if cache is None:
        cache = _KINEMATICS.data = {}
    entry = cache.get(id(m))
    if entry is None or entry[0] is not m:
        if len(cache) >= 8:
            cache.pop(next(iter(cache)))
        entry = cache[id(m)] = (m, mujoco.MjData(m))  # the model held: its id is not reused while cached
    return entry[1]


def body_poses(scene, q: np.ndarray) -> tuple[list[str], np.ndarray, np.ndarray, np.ndarray]:
    """World poses (positions (K, B, 3), wxyz quaternions (K, B, 4)) of the robot's and tool's bodies,
    and the tool tip's quaternion (K, 4), at each row of joint positions q (K, n joints)."""
    # the scene builder (dm_control), only to name a scene's tool bodies
    from iiwa_wipe.scenes.builder import tool_prefix

    m = scene.model
    d = _kinematics_data(m)
    bodies = robot_bodies(scene)
    names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, b) for b in bodies]
    tip = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, tool_prefix(scene.robot) + "tip")
    # Every body's pose at each row, copied whole (the robot's bodies are picked out after the loop).
    xpos = np.empty((q.shape[0], m.nbody, 3))
    xquat = np.empty((q.shape[0], m.nbody, 4))
    tip_quat = np.empty((q.shape[0], 4))
    adr = np.asarray(scene.joint_qpos_adr, dtype=np.intp)
    qpos, body_xpos, body_xquat, tip_xmat = d.qpos, d.xpos, d.xquat, d.site_xmat[tip]  # views, looked up once
    for k, row in enumerate(q):
        qpos[adr] = row
        mujoco.mj_kinematics(m, d)
        xpos[k], xquat[k] = body_xpos, body_xquat
        mujoco.mju_mat2Quat(tip_quat[k], tip_xmat)  # matrix_quat_wxyz, without its checks in the loop
    return names, xpos[:, bodies], xquat[:, bodies], tip_quat
