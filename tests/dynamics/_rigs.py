"""Small rigs and motions shared by the spring-bone tests."""

from __future__ import annotations

import numpy as np

from animkit.dynamics import ColliderGroup, SpringBones, SpringChain, SpringCollider
from animkit.rig import Skeleton, forward_kinematics

NAMES = ["hips", "head", "h1", "h2", "h3", "h4"]
HEAD_SPHERE = (0.11, (0.0, 0.08, 0.0))
HIT = 0.02


def hair_rig() -> Skeleton:
    """A root, a head and a 4-bone ponytail hanging behind the head (metres, y up)."""
    return Skeleton.from_arrays(
        NAMES, [-1, 0, 1, 2, 3, 4],
        [[0, 1, 0], [0, 0.5, 0], [0, 0.1, -0.12], [0, -0.08, 0], [0, -0.08, 0], [0, -0.08, 0]],
        [[0, 0.5, 0], [0, 0.2, 0], [0, -0.08, 0], [0, -0.08, 0], [0, -0.08, 0], [0, -0.08, 0]],
        joint_kinds=["free", "ball", "ball", "ball", "ball", "ball"])


def hair_springs(sk: Skeleton, **kw) -> SpringBones:
    params = {"stiffness": 1.0, "gravity_power": 1.0, "drag_force": 0.4, "hit_radius": HIT} | kw
    return SpringBones(
        sk, [SpringChain(("h1", "h2", "h3", "h4"), collider_groups=(0,), name="ponytail", **params)],
        [SpringCollider("head", HEAD_SPHERE[0], HEAD_SPHERE[1]),
         SpringCollider("hips", 0.1, (0.0, 0.2, 0.0), (0.0, 0.45, 0.0))],
        [ColliderGroup((0, 1), "body")])


def body_pose(t):
    """Root sway and a nodding, turning head: a smooth continuous motion."""
    t = np.atleast_1d(np.asarray(t, dtype=float))
    p = np.zeros((t.size, 6, 3))
    tr = np.zeros((t.size, 6, 3))
    tr[:, 0, 0] = 0.15 * np.sin(2 * np.pi * 1.0 * t)
    tr[:, 0, 2] = 0.1 * np.sin(2 * np.pi * 0.7 * t)
    p[:, 1, 1] = 0.6 * np.sin(2 * np.pi * 0.8 * t)
    p[:, 1, 0] = 0.3 * np.sin(2 * np.pi * 1.3 * t)
    return p, tr


def world_fn(sk: Skeleton):
    def world(t):
        p, tr = body_pose(t)
        return forward_kinematics(sk, p, tr, backend="numpy").local_from_bone
    return world
