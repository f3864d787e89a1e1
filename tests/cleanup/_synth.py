"""Synthetic test material: mocap noise and spikes on a clean motion, a synthetic gait with known contacts."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from animkit.rig import Skeleton, joint_angles_from_local
from animkit.rig.motion import Motion
from animkit.transforms import matrix_from_quat, quat_exp, quat_from_axis_angle, quat_multiply


def rms_joint_error(a: Motion, b: Motion, height: float) -> float:
    """Root-mean-square joint position distance of two motions of one skeleton, in body heights."""
    pa = a.fk(backend="numpy").positions
    pb = b.fk(backend="numpy").positions
    return float(np.sqrt(np.mean(np.sum((pa - pb) ** 2, axis=-1)))) / height


def add_mocap_noise(m: Motion, rng: np.random.Generator, sigma: float, spike_fraction: float = 0.0,
                    spike_joints: int = 3, spike_deg: tuple[float, float] = (15.0, 45.0)
                    ) -> tuple[Motion, np.ndarray]:
    """Gaussian jitter of ``sigma`` radians (rotation vectors) on every rotating joint, plus spikes: in a
    ``spike_fraction`` of the frames (not the first or last two), ``spike_joints`` random joints turned by
    15-45 degrees about random axes.  Returns the noisy motion and the (F, J) mask of spiked values."""
    sk = m.skeleton
    q = m.quaternions()
    F, J = q.shape[:2]
    rot = sk.dof_mask.any(axis=-1)
    jitter = rng.normal(scale=sigma, size=(F, J, 3)) * rot[None, :, None]
    qn = quat_multiply(q, quat_exp(jitter))
    truth = np.zeros((F, J), dtype=bool)
    n_spikes = round(spike_fraction * F)
    if n_spikes:
        frames = rng.choice(np.arange(2, F - 2), size=n_spikes, replace=False)
        joints = np.flatnonzero(rot)
        for f in frames:
            js = rng.choice(joints, size=spike_joints, replace=False)
            axes = rng.normal(size=(spike_joints, 3))
            axes /= np.linalg.norm(axes, axis=1, keepdims=True)
            ang = np.deg2rad(rng.uniform(*spike_deg, size=spike_joints))
            qn[f, js] = quat_multiply(qn[f, js], quat_from_axis_angle(axes, ang))
            truth[f, js] = True
    rot = joint_angles_from_local(sk, matrix_from_quat(qn), frame="joint", reference=m.rotations, chain=False)
    return replace(m, rotations=rot), truth


def gait_points(fps: float = 120.0, height: float = 1.7):
    """A synthetic two-foot gait: heel and toe trajectories (F, 2, 3), y up, and the true contact mask (F, 2).

    Each foot alternates 0.6 s planted (perfectly still on the floor) and 0.4 s of swing, moving forward at a
    constant 1.5 m/s horizontal speed on a parabolic arc 10 cm high (so it leaves and reaches the ground moving);
    the right foot runs half a cycle behind.  The toe is 15 cm in front of the heel and 4 cm lower.
    """
    stance, swing = int(0.6 * fps), int(0.4 * fps)
    cycle = stance + swing
    F = 4 * cycle
    heel = np.zeros((F, 2, 3))
    contact = np.zeros((F, 2), dtype=bool)
    step = 1.5 * (swing + 1) / fps  # metres per swing: (swing + 1) frame steps of 1.5 m/s
    f = np.arange(F)
    for i, offset in enumerate((0, cycle // 2)):
        k = (f + offset) % cycle
        done = (f + offset) // cycle  # swings completed before this cycle
        m = np.where(k >= stance, k - stance + 1, 0)  # frame of the swing, 1..swing
        s = m / (swing + 1)
        contact[:, i] = k < stance
        heel[:, i, 0] = 0.15 if i == 0 else -0.15
        heel[:, i, 1] = 0.08 + 0.10 * 4 * s * (1 - s)
        heel[:, i, 2] = step * (done + s)
    toe = heel + np.array([0.0, -0.04, 0.15])
    return heel, toe, contact, height


def leg_skeleton() -> Skeleton:
    """Hips, a left and a right leg (UpLeg, Leg, Foot, ToeBase, CMU names), 1.7 units tall, y up, facing +z."""
    names = ["Hips", "LeftUpLeg", "LeftLeg", "LeftFoot", "LeftToeBase",
             "RightUpLeg", "RightLeg", "RightFoot", "RightToeBase", "Spine", "Head"]
    parents = [-1, 0, 1, 2, 3, 0, 5, 6, 7, 0, 9]
    offsets = [[0, 0.95, 0], [0.1, 0, 0], [0, -0.43, 0.01], [0, -0.42, -0.01], [0, -0.06, 0.13],
               [-0.1, 0, 0], [0, -0.43, 0.01], [0, -0.42, -0.01], [0, -0.06, 0.13], [0, 0.3, 0], [0, 0.4, 0]]
    extents = [[0, 0.3, 0], [0, -0.43, 0.01], [0, -0.42, -0.01], [0, -0.06, 0.13], [0, 0, 0.05],
               [0, -0.43, 0.01], [0, -0.42, -0.01], [0, -0.06, 0.13], [0, 0, 0.05], [0, 0.4, 0], [0, 0.05, 0]]
    kinds = ["free"] + ["ball"] * 10
    return Skeleton.from_arrays(names, parents, offsets, extents, joint_kinds=kinds)
