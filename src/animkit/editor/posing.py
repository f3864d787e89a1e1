"""Posing: FK (per-DoF values, a rotate gizmo's world rotation, whole poses), geometry (FK, skinning, joints and
tips) and IK handles solved with :func:`animkit.ik.solve`."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import InvalidInputError
from .document import Document

__all__ = ["Posing"]

Array = NDArray[np.float64]


class Posing(Document):
    """FK and IK posing of the current pose, and the geometry it gives."""

    # ------------------------------------------------------------------ FK posing
    def dof_limits(self, bone: int | str | None = None) -> tuple[Array, Array, NDArray[np.bool_]]:
        """(lower (3,), upper (3,), active (3,)) of ``bone``'s pose components."""
        b = self.selected if bone is None else self.bone_index(bone)
        sk = self.skeleton
        return np.asarray(sk.lower[b]), np.asarray(sk.upper[b]), np.asarray(sk.dof_mask[b])

    def set_dof(self, component: int, value: float, bone: int | str | None = None) -> float:
        """Set one pose component of ``bone`` (default: selected) clamped to its limits; returns the value set.

        A drag of the same slider merges into one undo step.
        """
        b = self.selected if bone is None else self.bone_index(bone)
        k = int(component)
        if k not in (0, 1, 2):
            raise InvalidInputError(f"component must be 0, 1 or 2, got {component!r}")
        v = float(value)
        if not np.isfinite(v):
            raise InvalidInputError(f"value must be finite, got {value!r}")
        lo, hi, active = self.dof_limits(b)
        if not active[k]:
            return float(self.doc.pose[b, k])
        self._edit(("dof", b, k))
        self.doc.pose[b, k] = float(np.clip(v, lo[k], hi[k]))
        return float(self.doc.pose[b, k])

    def bone_world_rotation(self, bone: int | str | None = None) -> Array:
        """World rotation (3, 3) of ``bone``'s frame in the current pose (what an FK rotate gizmo shows)."""
        b = self.selected if bone is None else self.bone_index(bone)
        return np.asarray(self.fk().world_from_bone)[b, :3, :3].copy()

    def set_bone_rotation(self, world_rotation: ArrayLike, bone: int | str | None = None) -> Array:
        """FK with a rotate gizmo: give ``bone`` (default: selected) the world rotation (3, 3) as far as its
        joint allows; returns the new pose row (3,).

        The joint rotation is ``A^T R_rest^T R_parent^T R A`` (``A`` the joint axes); ball / free joints take its
        Euler angles in their order, hinges the twist about their axis (the rest of the rotation is dropped), the
        pose row nearest the current one (:func:`animkit.rig.joint_angles_from_local`); the result is clamped to
        the limits.  A gizmo drag is one undo step.
        """
        from ..rig import joint_angles_from_local

        b = self.selected if bone is None else self.bone_index(bone)
        r = np.asarray(world_rotation, dtype=float)
        if r.shape != (3, 3) or not np.isfinite(r).all():
            raise InvalidInputError(f"world_rotation must be a finite (3, 3) matrix, got shape {r.shape}")
        u, _, vt = np.linalg.svd(r)  # the nearest rotation: gizmo values arrive rounded
        r = u @ vt
        if np.linalg.det(r) < 0:
            raise InvalidInputError("world_rotation must be a rotation (det > 0), got a reflection")
        sk = self.skeleton
        kind = sk.joint_kinds[b]
        if kind not in ("ball", "free", "hinge"):
            return self.doc.pose[b].copy()
        fk = self.fk()
        p = int(sk.parents[b])
        r_parent = np.asarray(fk.world_from_bone)[p, :3, :3] if p >= 0 else np.eye(3)
        # the joint's local rotation; its pose row nearest the current one (a drag moves smoothly)
        row = joint_angles_from_local(sk, (r_parent.T @ r)[None], joints=[b], reference=self.doc.pose[b][None])[0]
        row = np.where(sk.dof_mask[b], np.clip(row, sk.lower[b], sk.upper[b]), 0.0)
        self._edit(("rot", b))
        self.doc.pose[b] = row
        return row.copy()

    def set_pose(self, pose: ArrayLike, translations: ArrayLike | None = None) -> None:
        """Replace the whole pose (clamped to the limits); one undo step."""
        p = self.skeleton.clamp_pose(np.asarray(pose, dtype=float))
        if p.shape != (self.n_bones, 3):
            raise InvalidInputError(f"pose must have shape ({self.n_bones}, 3), got {p.shape}")
        self._edit()
        self.doc.pose = p
        if translations is not None:
            t = np.array(translations, dtype=float)
            if t.shape != (self.n_bones, 3):
                raise InvalidInputError(f"translations must have shape ({self.n_bones}, 3), got {t.shape}")
            self.doc.translations = t

    # ------------------------------------------------------------------ geometry
    def fk(self, pose: ArrayLike | None = None, translations: ArrayLike | None = None) -> Any:
        """:func:`animkit.rig.forward_kinematics` of the current (or given) pose."""
        from ..rig import forward_kinematics

        return forward_kinematics(self.skeleton, self.doc.pose if pose is None else pose,
                                  self.doc.translations if translations is None else translations, backend="numpy")

    def skinned_vertices(self) -> Array | None:
        """Posed vertices (V, 3) by linear blend skinning, or None without a mesh."""
        if self.model.positions is None:
            return None
        from ..skinning import linear_blend_skinning

        fk = self.fk()
        return np.asarray(linear_blend_skinning(self.model.positions, self.doc.weights, fk.pose_from_bind,
                                                backend="numpy"))

    def joints_and_tips(self) -> tuple[Array, Array]:
        """Joint origins (J, 3) and bone tips (J, 3) of the current pose, rig-local space."""
        fk = self.fk()
        return np.asarray(fk.positions), np.asarray(fk.tips)

    # ------------------------------------------------------------------ IK
    def _ik_skeleton(self, bone: int) -> Any:
        """The rig with only the handle's chain free (the root held: IK never slides the character)."""
        sk = self.skeleton
        mask = np.zeros_like(np.asarray(sk.dof_mask))
        for bones in (sk.chain(b) for b in self.doc.handles):
            for c in bones:
                mask[c] = sk.dof_mask[c]
        for r in sk.roots:
            mask[r] = False
        kinds = tuple("ball" if k == "free" else k for k in sk.joint_kinds)
        return dataclasses.replace(sk, dof_mask=mask, joint_kinds=kinds)

    def add_handle(self, bone: int | str | None = None, target: ArrayLike | None = None) -> Array:
        """Add (or move) an IK handle on ``bone``'s tip (default: selected bone, at its current tip)."""
        b = self.selected if bone is None else self.bone_index(bone)
        if target is None:
            tgt = self.joints_and_tips()[1][b].copy()
        else:
            tgt = np.array(target, dtype=float)
            if tgt.shape != (3,) or not np.isfinite(tgt).all():
                raise InvalidInputError(f"handle target must be 3 finite numbers, got {target!r}")
        self._edit()
        self.doc.handles[b] = tgt
        return tgt.copy()

    def remove_handle(self, bone: int | str | None = None) -> None:
        b = self.selected if bone is None else self.bone_index(bone)
        if b in self.doc.handles:
            self._edit()
            del self.doc.handles[b]

    def handle_loss(self) -> float:
        """The lecture's IK loss ``sum 1/2 |tip - target|^2`` over the handles at the current pose."""
        if not self.doc.handles:
            return 0.0
        tips = self.joints_and_tips()[1]
        return float(sum(0.5 * np.sum((tips[b] - t) ** 2) for b, t in self.doc.handles.items()))

    def move_handle(self, target: ArrayLike, bone: int | str | None = None, *, steps: int = 50) -> Any:
        """Move a handle's target and re-solve IK warm-started from the current pose (:func:`animkit.ik.solve`,
        DLS); returns the :class:`animkit.ik.IKResult`.  A drag of the same handle merges into one undo step."""
        b = self.selected if bone is None else self.bone_index(bone)
        if b not in self.doc.handles:
            raise InvalidInputError(f"bone {self.skeleton.names[b]!r} has no IK handle; add one first")
        tgt = np.array(target, dtype=float)
        if tgt.shape != (3,) or not np.isfinite(tgt).all():
            raise InvalidInputError(f"handle target must be 3 finite numbers, got {target!r}")
        self._edit(("ik", b))
        self.doc.handles[b] = tgt
        return self._solve_ik(steps)

    def _solve_ik(self, steps: int = 50) -> Any:
        from ..ik import solve

        b = next(iter(self.doc.handles))
        res = solve(self._ik_skeleton(b), dict(self.doc.handles), pose=self.doc.pose,
                    translations=self.doc.translations, steps=steps, restarts=0, seed=0,
                    backend=self.ik_backend)
        self.doc.pose = self.skeleton.clamp_pose(np.asarray(res.pose))
        self.last_ik = res
        return res

