"""Blender reads a glb or BVH file and reports what it shows (run by test_peer_blender.py with a Python that has bpy).

Usage: python blender_probe.py IN (.glb | .bvh) OUT.json --times 0,0.1,... [--animation NAME] [--vertices]

Blender is Z-up: its importers turn glTF / BVH Y-up coordinates into (x, -z, y); the positions reported here are
in Blender's world, as a user sees them.  Reported per time: every pose bone's head (the joint) by bone name,
optionally the evaluated (skinned) vertices of every mesh object, and the lights' energy, the cameras' vertical
field of view and the materials' base colours.
"""

from __future__ import annotations

import argparse
import json
import math
import sys


def main() -> int:
    import bpy

    ap = argparse.ArgumentParser()
    ap.add_argument("src")
    ap.add_argument("out")
    ap.add_argument("--times", required=True)
    ap.add_argument("--animation", default=None)
    ap.add_argument("--vertices", action="store_true")
    ap.add_argument("--fps", type=float, default=30.0)
    a = ap.parse_args()
    times = [float(x) for x in a.times.split(",") if x]
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    if a.src.lower().endswith(".bvh"):
        bpy.ops.import_anim.bvh(filepath=a.src, update_scene_fps=True, update_scene_duration=True,
                                use_fps_scale=False, frame_start=1)
        fps = scene.render.fps / scene.render.fps_base
        start = 1.0
    else:
        scene.render.fps, scene.render.fps_base = round(a.fps), 1.0
        bpy.ops.import_scene.gltf(filepath=a.src)
        fps = a.fps
        start = 0.0
    arms = [o for o in scene.objects if o.type == "ARMATURE"]
    if a.animation is not None:
        act = next((x for x in bpy.data.actions if x.name == a.animation or x.name.startswith(a.animation)), None)
        if act is None:
            print(f"no action {a.animation!r} in {[x.name for x in bpy.data.actions]}", file=sys.stderr)
            return 2
        for arm in arms:
            ad = arm.animation_data or arm.animation_data_create()
            for track in list(ad.nla_tracks):
                ad.nla_tracks.remove(track)
            ad.action = act
            slots = getattr(act, "slots", None)
            if slots is not None and len(slots):
                ad.action_slot = slots[0]
    out = {"armatures": [{"object": arm.name, "data": arm.data.name} for arm in arms],
           "actions": [x.name for x in bpy.data.actions], "frames": []}
    for t in times:
        f = start + t * fps
        scene.frame_set(math.floor(f), subframe=f - math.floor(f))
        dg = bpy.context.evaluated_depsgraph_get()
        frame = {"bones": {}, "vertices": {}, "lights": {}, "cameras": {}, "materials": {}}
        for arm in arms:
            for pb in arm.pose.bones:
                frame["bones"][pb.name] = list(arm.matrix_world @ pb.head)
        if a.vertices:
            for obj in scene.objects:
                if obj.type != "MESH":
                    continue
                ev = obj.evaluated_get(dg)
                mesh = ev.to_mesh()
                mw = ev.matrix_world
                frame["vertices"][obj.name] = [list(mw @ v.co) for v in mesh.vertices]
                ev.to_mesh_clear()
        for obj in scene.objects:
            ev = obj.evaluated_get(dg)
            if obj.type == "LIGHT":
                frame["lights"][obj.name] = {"energy": ev.data.energy, "color": list(ev.data.color)}
            elif obj.type == "CAMERA":
                frame["cameras"][obj.name] = {"angle_y": ev.data.angle_y, "lens": ev.data.lens}
        for mat in bpy.data.materials:
            if mat.node_tree is None:
                continue
            bsdf = next((n for n in mat.node_tree.nodes if n.type == "BSDF_PRINCIPLED"), None)
            if bsdf is not None:
                frame["materials"][mat.name] = list(bsdf.inputs["Base Color"].default_value)
        out["frames"].append(frame)
    with open(a.out, "w") as fh:
        json.dump(out, fh)
    return 0


if __name__ == "__main__":
    sys.exit(main())
