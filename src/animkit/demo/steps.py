"""The stages of :func:`animkit.demo.run_demo` that compute on the character: the IK reach for the doorknob, the
weight heat map, and the glTF / clip export.

The reach solves the right arm (upper arm, elbow hinge, wrist) as its own small rig rooted at the shoulder, frame
by frame from the previous frame's answer, with damped least squares (:func:`animkit.ik.solve`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .output import write_png
from .scenario import DEG, HAND, HEAT_BONE, KNOB_COLOR, KNOB_COLORS, LIGHT, ZOOM

__all__ = ["arm_chain", "export_glb_and_clip", "solve_reach", "weights_png"]

Array = NDArray[np.float64]


def arm_chain(sk: Any) -> tuple[Any, tuple[int, ...]]:
    """The right arm (upper arm, forearm, hand) as its own rig rooted at the shoulder joint, for IK."""
    from ..rig import Skeleton

    idx = (sk.index("upper_arm_r"), sk.index("forearm_r"), sk.index(HAND))
    ix = list(idx)
    off = np.array(sk.offsets[ix])
    off[0] = 0.0  # the chain's root sits at the shoulder; its placement comes from the keyed body per frame
    sub = Skeleton.from_arrays(
        [sk.names[i] for i in idx], [-1, 0, 1], off, sk.extents[ix], axes=sk.axes[ix],
        rest_rotations=sk.rest_rotations[ix], joint_kinds=[sk.joint_kinds[i] for i in idx],
        euler_orders=[sk.euler_orders[i] for i in idx], joint_axis=sk.joint_axis[ix], lower=sk.lower[ix],
        upper=sk.upper[ix], radii=sk.radii[ix])
    return sub, idx


def solve_reach(sk: Any, body: Array, trans: Array, targets: Array, ik_backend: str = "numpy"
                 ) -> tuple[Array, Array, dict[str, Any]]:
    """IK per frame (warm starts) for the right arm; returns the full poses, the hand tips and solver stats."""
    from ..ik import solve
    from ..rig import forward_kinematics

    sub, idx = arm_chain(sk)
    fk = forward_kinematics(sk, body, trans, backend="numpy")
    ua = idx[0]
    parent = int(sk.parents[ua])
    shift = np.eye(4)
    shift[:3, 3] = sk.offsets[ua]
    world_from_chain = np.asarray(fk.local_from_bone)[:, parent] @ shift  # (F, 4, 4)
    chain_from_world = np.linalg.inv(world_from_chain)
    local_t = np.einsum("fij,fj->fi", chain_from_world[:, :3, :3], targets) + chain_from_world[:, :3, 3]
    poses = np.array(body)
    q = np.asarray(body[0, list(idx)])
    steps = np.zeros(len(targets), dtype=np.int64)
    conv = np.zeros(len(targets), dtype=bool)
    for f in range(len(targets)):  # frame f starts from frame f-1's answer: continuous, no branch flips
        res = solve(sub, {HAND: local_t[f]}, pose=q, method="dls", tol=1e-5, restarts=0, backend=ik_backend)
        q = np.asarray(res.pose)
        poses[f, list(idx)] = q
        steps[f] = int(res.steps)
        conv[f] = bool(res.converged)
    tips = np.asarray(forward_kinematics(sk, poses, trans, backend="numpy").tips, dtype=np.float64)[:, sk.index(HAND)]
    return poses, tips, {"steps": steps, "converged": conv}


def export_glb_and_clip(out: Path, ch: Any, poses: Array, trans: Array, times: Array, fps: float, clip: Any,
                        door: Any, knob: Any, cam: Any) -> tuple[Path, Path]:
    """glb (rig + skinned mesh + door and knob with their materials + the camera and key light + the baked
    animation with the keyed zoom, light and knob colour as KHR_animation_pointer tracks) and the clip as JSON."""
    from ..animation import Clip, clip_from_poses, save_clip
    from ..io.gltf import GltfCamera, GltfLight, GltfMaterial, export_glb
    from ..skinning import vertex_normals

    sk = ch.skeleton
    # every frame a key: bones/<b>/euler (ball), .../angle (hinge), bones/hips/translation; the keyed camera
    # zoom (written as the camera's yfov), light intensity and knob colour as they were keyed
    baked = clip_from_poses(sk, times, poses, trans, kind="linear", name="demo")
    keyed = [c for c in clip.channels if c.path in (ZOOM, LIGHT, KNOB_COLOR)]
    baked = Clip("demo", baked.duration, list(baked.channels) + keyed)
    dpos, kpos = np.asarray(door.positions)[0], np.asarray(knob.positions)[0]
    dtri, ktri = np.asarray(door.triangles), np.asarray(knob.triangles)
    meshes = [
        {"name": "humanoid", "positions": ch.positions, "normals": ch.normals, "triangles": ch.triangles,
         "weights": ch.weights, "material": "skin"},
        {"name": "door", "positions": dpos, "normals": vertex_normals(dpos, dtri), "triangles": dtri,
         "material": "door"},
        {"name": "knob", "positions": kpos, "normals": vertex_normals(kpos, ktri), "triangles": ktri,
         "material": "knob"},
    ]
    materials = [GltfMaterial("skin", np.array([0.80, 0.64, 0.52, 1.0])),
                 GltfMaterial("door", np.array([0.55, 0.38, 0.22, 1.0])),
                 GltfMaterial("knob", np.array([*KNOB_COLORS[0], 1.0]))]
    # the fitted camera of the render (before its keyed zoom), and the key light shining the way it looks (the
    # renderer's light sits over the camera's shoulder)
    world_from_camera = np.linalg.inv(cam.camera_from_world())
    camera = GltfCamera("main", yfov=float(cam.fov_y), znear=float(cam.near), zfar=float(cam.far))
    light = GltfLight("key", "directional", intensity=1.0)
    glb = out / "demo.glb"
    export_glb(glb, sk, meshes, [baked], fps=fps, materials=materials, cameras=[(camera, world_from_camera)],
               lights=[(light, world_from_camera)])
    cpath = out / "demo_keys.clip.json"
    save_clip(clip, cpath)
    return glb, cpath


def weights_png(files: dict[str, Path], out: Path, ch: Any, wh: tuple[int, int], backend: str) -> None:
    """The capsule weights of :data:`HEAT_BONE` as a heat map on the bind-pose mesh (blue 0 -> red 1)."""
    from ..render import Mesh, fit_camera, render_frames
    from ..skinning import weight_colors

    colors = np.asarray(weight_colors(ch.bone_weights(HEAT_BONE)))
    sk = ch.skeleton
    from ..rig import forward_kinematics

    fk = forward_kinematics(sk, sk.zero_pose(), backend="numpy")
    j = sk.index(HEAT_BONE)
    # frame the upper body around the bone, from the front-left
    sel = np.linalg.norm(ch.positions - 0.5 * (fk.positions[j] + fk.tips[j]), axis=1) < 0.55
    cam = fit_camera(ch.positions[sel], aspect=wh[0] / wh[1], azimuth=25 * DEG, elevation=10 * DEG, margin=0.02)
    img = render_frames(Mesh(ch.positions, ch.triangles, colors), camera=cam, size=wh, backend=backend,
                        ambient=0.55, grid=False)
    files["weights"] = write_png(out / f"weights_{HEAT_BONE}.png", np.asarray(img[0]))
