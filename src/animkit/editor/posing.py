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

        b = self.selected if bone is None else self.bone_index(bone)
        r = np.asarray(world_rotation, dtype=float)
        if r.shape != (3, 3) or not np.isfinite(r).all():
            raise InvalidInputError(f"world_rotation must be a finite (3, 3) matrix, got shape {r.shape}")
        u, _, vt = np.linalg.svd(r)  # the nearest rotation: gizmo values arrive rounded
        r = u @ vt
        if np.linalg.det(r) < 0:
            raise InvalidInputError("world_rotation must be a rotation (det > 0), got a reflection")
        if self.skeleton.joint_kinds[b] not in ("ball", "free", "hinge"):
            return self.doc.pose[b].copy()
        row = self._row_for_world_rotation(b, r, np.asarray(self.fk().world_from_bone))
        self._edit(("rot", b))
        self.doc.pose[b] = row
        return row.copy()

    def _row_for_world_rotation(self, b: int, r: Array, world: Array) -> Array:
        """The pose row (3,) giving bone ``b`` the world rotation ``r`` (3, 3) as far as its joint allows, nearest
        the current row, clamped (``world``: the current world_from_bone (J, 4, 4))."""
        from ..rig import joint_angles_from_local

        sk = self.skeleton
        p = int(sk.parents[b])
        r_parent = world[p, :3, :3] if p >= 0 else np.eye(3)
        # the joint's local rotation; its pose row nearest the current one (a drag moves smoothly)
        row = joint_angles_from_local(sk, (r_parent.T @ r)[None], joints=[b], reference=self.doc.pose[b][None])[0]
        return np.asarray(np.where(sk.dof_mask[b], np.clip(row, sk.lower[b], sk.upper[b]), 0.0))

    def set_translation(self, value: ArrayLike, bone: int | str | None = None, *,
                        component: int | None = None) -> Array:
        """Move a free joint (a root: the character's placement): its translation row (3,), added to its offset
        in the parent's frame (the ``bones/<bone>/translation`` channel); ``component``: set only that one.
        A drag (the G gizmo, a Pos slider) is one undo step.  Returns the new row."""
        b = self.selected if bone is None else self.bone_index(bone)
        kind = self.skeleton.joint_kinds[b]
        if kind != "free":
            raise InvalidInputError(f"only a free joint translates; {self.skeleton.names[b]!r} is a {kind} joint "
                                    "(move it with its parent, or pull its tip with an IK handle)")
        row = self.doc.translations[b].copy()
        if component is None:
            v = np.asarray(value, dtype=float).reshape(-1)
            if v.shape != (3,) or not np.isfinite(v).all():
                raise InvalidInputError(f"translation must be 3 finite numbers, got {value!r}")
            row = v
        else:
            k = int(component)
            x = float(value)  # type: ignore[arg-type]
            if k not in (0, 1, 2) or not np.isfinite(x):
                raise InvalidInputError(f"translation component must be 0, 1 or 2 with a finite value, got "
                                        f"{component!r}, {value!r}")
            row[k] = x
        self._edit(("trans", b))
        self.doc.translations[b] = row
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

    def skin_matrices(self, pose: ArrayLike | None = None, translations: ArrayLike | None = None) -> Array:
        """Skin matrices (..., J, 4, 4) of the current (or given) pose: FK's ``pose_from_bind``, times the file's
        rest skin matrices when the model keeps them (``model.bind_correction``, see :class:`_Model`)."""
        m = np.asarray(self.fk(pose, translations).pose_from_bind)
        c = self.model.bind_correction
        return m if c is None else np.asarray(m @ c)

    def skinned_vertices(self, pose: ArrayLike | None = None, translations: ArrayLike | None = None) -> Array | None:
        """Posed vertices (V, 3) (or (..., V, 3) for a batch of poses) by linear blend skinning
        (:func:`animkit.skinning.linear_blend_skinning` with :meth:`skin_matrices`), or None without a mesh."""
        if self.model.positions is None:
            return None
        from ..skinning import linear_blend_skinning

        return np.asarray(linear_blend_skinning(self.model.positions, self.doc.weights,
                                                self.skin_matrices(pose, translations), backend="numpy"))

    def joints_and_tips(self) -> tuple[Array, Array]:
        """Joint origins (J, 3) and bone tips (J, 3) of the current pose, rig-local space."""
        fk = self.fk()
        return np.asarray(fk.positions), np.asarray(fk.tips)

    # ------------------------------------------------------------------ IK
    def ik_chain(self, bone: int | str | None = None, chain: int | None = None) -> list[int]:
        """The bones an IK handle on ``bone`` moves: the bone and its ``chain - 1`` nearest ancestors, roots
        excluded (IK never slides or turns the whole character); ``chain`` default: the handle's."""
        b = self.selected if bone is None else self.bone_index(bone)
        n = self.doc.handles[b].chain if chain is None else int(chain)
        sk = self.skeleton
        out: list[int] = []
        j = b
        while j >= 0 and len(out) < n and int(sk.parents[j]) >= 0:
            out.append(j)
            j = int(sk.parents[j])
        return out

    def _ik_skeleton(self) -> Any:
        """The rig with only the handles' chains free (cached per set of chains)."""
        sk = self.skeleton
        free = tuple(sorted({c for b in self.doc.handles for c in self.ik_chain(b)}))
        cached = self._ik_rig
        if cached is not None and cached[0] == free:
            return cached[1]
        mask = np.zeros_like(np.asarray(sk.dof_mask))
        for c in free:
            mask[c] = sk.dof_mask[c]
        kinds = tuple("ball" if k == "free" else k for k in sk.joint_kinds)
        rig = dataclasses.replace(sk, dof_mask=mask, joint_kinds=kinds)
        self._ik_rig = (free, rig)
        return rig

    def add_handle(self, bone: int | str | None = None, target: ArrayLike | None = None, *, chain: int = 3,
                   pole: ArrayLike | None = None) -> Array:
        """Add (or replace) an IK handle on ``bone``'s tip (default: selected bone, at its current tip), moving
        ``chain`` bones (:meth:`ik_chain`), optionally bending towards ``pole`` (3,); returns the target."""
        from .document import Handle, _frozen

        b = self.selected if bone is None else self.bone_index(bone)
        tgt = self.joints_and_tips()[1][b].copy() if target is None else self._point(target, "handle target")
        n = self._check_chain(b, chain)
        self._edit()
        self.doc.handles[b] = Handle(_frozen(tgt), n, None if pole is None else _frozen(self._point(pole, "pole")))
        return tgt.copy()

    @staticmethod
    def _point(p: ArrayLike, what: str) -> Array:
        a = np.array(p, dtype=float)
        if a.shape != (3,) or not np.isfinite(a).all():
            raise InvalidInputError(f"{what} must be 3 finite numbers, got {p!r}")
        return a

    def _check_chain(self, b: int, chain: Any) -> int:
        n = int(chain)
        if n != chain or n < 1:
            raise InvalidInputError(f"chain must be a whole number of bones >= 1, got {chain!r}")
        if int(self.skeleton.parents[b]) < 0:
            raise InvalidInputError(f"{self.skeleton.names[b]!r} is a root: IK never moves the whole character "
                                    "(put the handle on a bone below it)")
        return n

    def set_handle_options(self, bone: int | str | None = None, *, chain: int | None = None,
                           pole: ArrayLike | str | None = "keep") -> Any:
        """Change a handle's chain length and / or pole target (``pole=None`` removes it) and re-solve; one undo
        step per drag of the same option.  Returns the :class:`animkit.ik.IKResult`."""
        from .document import Handle, _frozen

        b = self.selected if bone is None else self.bone_index(bone)
        h = self.handle(b)
        n = h.chain if chain is None else self._check_chain(b, chain)
        if isinstance(pole, str):
            if pole != "keep":
                raise InvalidInputError(f"pole must be 3 numbers, None or 'keep', got {pole!r}")
            new_pole = h.pole
        else:
            new_pole = None if pole is None else _frozen(self._point(pole, "pole"))
        self._edit(("ik-options", b, chain is not None))
        self.doc.handles[b] = Handle(h.target, n, new_pole)
        return self._solve_ik()

    def remove_handle(self, bone: int | str | None = None) -> None:
        b = self.selected if bone is None else self.bone_index(bone)
        if b in self.doc.handles:
            self._edit()
            del self.doc.handles[b]
            self.doc.handle_keys.pop(b, None)

    def handle_loss(self) -> float:
        """The lecture's IK loss ``sum 1/2 |tip - target|^2`` over the handles at the current pose."""
        if not self.doc.handles:
            return 0.0
        tips = self.joints_and_tips()[1]
        return float(sum(0.5 * np.sum((tips[b] - h.target) ** 2) for b, h in self.doc.handles.items()))

    def move_handle(self, target: ArrayLike, bone: int | str | None = None, *, steps: int = 50) -> Any:
        """Move a handle's target and re-solve IK warm-started from the current pose (:func:`animkit.ik.solve`,
        DLS); returns the :class:`animkit.ik.IKResult`.  A drag of the same handle merges into one undo step."""
        b = self.selected if bone is None else self.bone_index(bone)
        h = self.handle(b)
        tgt = self._point(target, "handle target")
        self._edit(("ik", b))
        self.doc.handles[b] = h.moved(tgt)
        return self._solve_ik(steps)

    def _solve_ik(self, steps: int = 50) -> Any:
        """Solve every handle from the current pose: DLS on the handles' chains (:func:`animkit.ik.solve`, no
        random restarts, so the result is a function of the start pose and the targets).

        A handle with a pole target also pulls, with a small weight, the tip of its chain's top bone (the
        middle joint: the elbow of a shoulder-elbow-wrist chain) towards the point of the pole's side of the
        swivel circle (the bend plane through the pole), a few rounds; a last pass without the poles puts the
        tips back on their targets exactly, inside the joint limits.
        """
        from ..ik import solve

        rig = self._ik_skeleton()
        targets: dict[int, Any] = {b: h.target for b, h in self.doc.handles.items()}
        poles = [(b, h) for b, h in self.doc.handles.items() if h.pole is not None and len(self.ik_chain(b)) >= 2]
        for _ in range(3 if poles else 0):
            pulls = dict(targets)
            for b, h in poles:
                top = self.ik_chain(b)[-1]
                want = self._pole_point(b, h)
                if want is not None and top not in pulls:
                    pulls[top] = {"target": want, "weight": 0.3}
            res = solve(rig, pulls, pose=self.doc.pose, translations=self.doc.translations, steps=steps,
                        restarts=0, seed=0, backend=self.ik_backend)
            self.doc.pose = self.skeleton.clamp_pose(np.asarray(res.pose))
        res = solve(rig, targets, pose=self.doc.pose, translations=self.doc.translations, steps=steps,
                    restarts=0, seed=0, backend=self.ik_backend)
        self.doc.pose = self.skeleton.clamp_pose(np.asarray(res.pose))
        self.last_ik = res
        return res

    def _pole_point(self, b: int, h: Any) -> Array | None:
        """Where handle ``b``'s middle joint would be with its chain turned towards ``h.pole``: on the circle of
        the current middle joint about the line from the chain's top joint to the target, on the pole's side."""
        chain = self.ik_chain(b)
        top = chain[-1]
        fk = self.fk()
        p_top = np.asarray(fk.positions)[top]
        mid = np.asarray(fk.tips)[top]
        axis = np.asarray(h.target) - p_top
        n = float(np.linalg.norm(axis))
        if n < 1e-12:
            return None
        axis = axis / n
        u = mid - p_top
        along = float(u @ axis)
        u_perp = u - axis * along
        w = np.asarray(h.pole) - p_top
        w_perp = w - axis * float(w @ axis)
        r = float(np.linalg.norm(u_perp))
        if float(np.linalg.norm(w_perp)) < 1e-9 * n:
            return None  # a pole on the line: no side to choose
        return np.asarray(p_top + axis * along + w_perp / float(np.linalg.norm(w_perp)) * max(r, 1e-3 * n))
