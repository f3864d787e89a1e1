"""A whole glTF document in other units or with another up axis, baked into its data (no extra scaled node).

With ``D = diag(s, s, s, 1)`` and ``Q`` the world rotation, every node's world transform becomes ``Q D W D^-1``:
node translations (and their animation tracks) are multiplied by ``s``, the roots' transforms (and tracks) are
rotated by ``Q``; mesh positions and morph deltas are multiplied by ``s``, inverse bind matrices get ``D IBM D^-1``
(their translations times ``s``).  Then every skinned or static vertex lands at ``Q D v`` -- exactly the old
scene, scaled and rotated -- and readers that ignore node scale (skeleton builders, BVH writers) see the new
lengths.  Camera clip planes and magnifications, and light ranges, scale too.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

from ..errors import InvalidInputError
from ..transforms import quat_from_matrix, quat_multiply, quat_normalize
from ._gltf_types import GltfAnimation, GltfDocument, GltfSampler

__all__ = ["transform_document"]

Array = NDArray[np.float64]


def transform_document(doc: GltfDocument, scale: float = 1.0, rotation: Array | None = None) -> GltfDocument:
    """``doc`` scaled by ``scale`` and turned by ``rotation`` (3, 3) about the origin (see the module docstring)."""
    s = float(scale)
    if not np.isfinite(s) or s <= 0:
        raise InvalidInputError(f"scale must be a positive finite number, got {scale!r}")
    q = np.eye(3) if rotation is None else np.asarray(rotation, dtype=float)
    if q.shape != (3, 3) or not np.allclose(q @ q.T, np.eye(3), atol=1e-9) or not np.isclose(np.linalg.det(q), 1):
        raise InvalidInputError("rotation must be a proper (3, 3) rotation matrix")
    if s == 1.0 and np.array_equal(q, np.eye(3)):
        return doc
    qq = quat_from_matrix(q)
    roots = {i for i, p in enumerate(doc.parents) if p < 0}
    nodes = []
    for i, nd in enumerate(doc.nodes):
        if nd.matrix is not None:
            m = nd.matrix.copy()
            m[:3, 3] *= s
            if i in roots:
                m[:3] = q @ m[:3]
            m.flags.writeable = False
            nodes.append(replace(nd, matrix=m, translation=m[:3, 3].copy()))
            continue
        t = np.asarray(nd.translation, dtype=float) * s
        r = np.asarray(nd.rotation, dtype=float)
        if i in roots:
            t, r = q @ t, quat_normalize(quat_multiply(qq, r))
        nodes.append(replace(nd, translation=t, rotation=r))
    anims = [_animation(a, s, q, qq, roots) for a in doc.animations]
    meshes = [replace(mesh, primitives=tuple(
        replace(p, positions=p.positions * s,
                morph_positions=None if p.morph_positions is None else p.morph_positions * s)
        for p in mesh.primitives)) for mesh in doc.meshes]
    skins = []
    for sk in doc.skins:
        ibm = np.array(sk.inverse_bind_matrices, dtype=float, copy=True)
        ibm[:, :3, 3] *= s  # D IBM D^-1
        skins.append(replace(sk, inverse_bind_matrices=ibm))
    cams = tuple(replace(c, znear=c.znear * s, zfar=None if c.zfar is None else c.zfar * s,
                         xmag=c.xmag * s, ymag=c.ymag * s) for c in doc.cameras)
    lights = tuple(replace(lt, range=None if lt.range is None else lt.range * s) for lt in doc.lights)
    return replace(doc, nodes=tuple(nodes), animations=tuple(anims), meshes=tuple(meshes), skins=tuple(skins),
                   cameras=cams, lights=lights)


def _animation(a: GltfAnimation, s: float, q: Array, qq: Array, roots: set[int]) -> GltfAnimation:
    samplers = list(a.samplers)
    done: set[int] = set()
    for c in a.channels:
        if c.sampler in done or c.path not in ("translation", "rotation"):
            continue
        if c.path == "rotation" and c.node not in roots:
            continue
        sm = samplers[c.sampler]

        def f(v: Array | None, path: str = c.path, root: bool = c.node in roots) -> Array | None:
            if v is None:
                return None
            v = np.asarray(v, dtype=float)
            if path == "translation":
                v = v * s
                return v @ q.T if root else v
            return quat_multiply(qq, v)  # linear in the components: keys and tangents alike

        out = f(sm.output)
        assert out is not None
        samplers[c.sampler] = GltfSampler(sm.input, out, sm.interpolation, f(sm.in_tangents), f(sm.out_tangents))
        done.add(c.sampler)
    return replace(a, samplers=tuple(samplers))
