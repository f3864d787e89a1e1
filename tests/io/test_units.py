"""Units and up axes: ``animkit.rig.units`` (scale, up axis, metres from the rest height), glTF documents scaled and
turned with the scale baked into their data, and ``--scale`` / ``--to-meters`` / ``--up`` of convert and render."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

from _helpers import DATA, assert_gltf_clean, run_cli
from animkit.io.bvh import read_bvh, write_bvh
from animkit.io.gltf import bake, load_scene, read_gltf, save_glb, transform_document
from animkit.rig.units import (
    CMU_METERS_PER_UNIT,
    change_up_axis,
    meters_per_unit,
    rest_height,
    scale_motion,
    up_axis_rotation,
)

CMU = DATA / "bvh" / "cmu_02_01.bvh"
FOX = DATA / "gltf" / "Fox" / "glTF-Binary" / "Fox.glb"
RIGGED = DATA / "gltf" / "RiggedFigure" / "glTF-Binary" / "RiggedFigure.glb"


def test_scale_and_up_axis_of_a_motion() -> None:
    m = read_bvh(CMU).motion
    ref = m.fk().positions
    assert_allclose(scale_motion(m, 0.5).fk().positions, 0.5 * ref, atol=1e-9)
    r = up_axis_rotation("y", "z")
    assert_allclose(r @ [0, 1, 0], [0, 0, 1])
    z = change_up_axis(m, "y", "z")
    assert_allclose(z.fk().positions, ref @ r.T, atol=1e-9)
    assert_allclose(change_up_axis(z, "z", "y").fk().positions, ref, atol=1e-9)
    # CMU: 24-ish units tall, the CMU factor makes it a 1.4-1.8 m person
    h = rest_height(m.skeleton)
    f, unit = meters_per_unit(m.skeleton)
    assert unit == "cmu" and f == CMU_METERS_PER_UNIT and 1.4 < h * f < 1.9
    assert meters_per_unit(scale_motion(m, CMU_METERS_PER_UNIT * 100).skeleton)[1] == "cm"


@pytest.mark.parametrize("model", [FOX, RIGGED])
def test_transform_document_moves_every_vertex_exactly(tmp_path: Path, model: Path) -> None:
    doc = read_gltf(model)
    r = up_axis_rotation("z", "y")
    out = transform_document(doc, 0.01, r)
    t = np.linspace(0, doc.animations[0].duration, 5)
    a, b = bake(doc, 0, times=t), bake(out, 0, times=t)
    for k in a:
        if k.startswith("vertices"):
            assert_allclose(b[k], 0.01 * a[k] @ r.T, atol=1e-9)
    assert_allclose(b["node_world"][..., :3, 3], 0.01 * a["node_world"][..., :3, 3] @ r.T, atol=1e-9)
    p = tmp_path / "t.glb"
    save_glb(p, out)
    assert_gltf_clean(p)
    # readers that ignore node scale see the new lengths: the skeleton's offsets are scaled
    sa, sb = load_scene(model).skeletons[0], load_scene(p).skeletons[0]
    assert_allclose(np.linalg.norm(sb.offsets[1:], axis=1), 0.01 * np.linalg.norm(sa.offsets[1:], axis=1),
                    rtol=1e-5, atol=1e-9)


def test_convert_to_meters_and_from_z_up(tmp_path: Path) -> None:
    src = read_bvh(CMU)
    ref = src.motion.fk().positions
    out = tmp_path / "m.glb"
    assert run_cli("convert", CMU, out, "--to-meters") == 0
    sk = load_scene(out).skeletons[0]
    assert 1.4 < rest_height(sk) < 1.9
    world = bake(read_gltf(out), 0, times=src.motion.times[:5])["node_world"]
    doc = read_gltf(out)
    idx = [doc.node_names.index(n) for n in src.skeleton.names]
    assert_allclose(world[:, idx][..., :3, 3], CMU_METERS_PER_UNIT * ref[:5], atol=1e-4)
    assert_gltf_clean(out)
    # a Z-up BVH (the same take turned) comes back Y-up with --up z
    zup = tmp_path / "z.bvh"
    write_bvh(zup, change_up_axis(src.motion, "y", "z"))
    back = tmp_path / "back.bvh"
    assert run_cli("convert", zup, back, "--up", "z", "--scale", 2) == 0
    d = read_bvh(back)
    order = [d.skeleton.index(n) for n in src.skeleton.names]
    assert_allclose(d.motion.fk().positions[:, order], 2 * ref, atol=1e-4)
    assert run_cli("convert", CMU, tmp_path / "x.glb", "--to-meters", "--scale", 2) == 1


def test_render_to_meters_keeps_the_figure(tmp_path: Path) -> None:
    from animkit.render import load_drawables

    a = np.asarray(load_drawables(CMU, still=True).meshes[0].positions)[0]
    b = np.asarray(load_drawables(CMU, still=True, to_meters=True).meshes[0].positions)[0]
    assert_allclose(b, a * CMU_METERS_PER_UNIT, atol=1e-9)
    g = np.asarray(load_drawables(FOX, still=True, scale=0.01).meshes[0].positions)[0]
    g0 = np.asarray(load_drawables(FOX, still=True).meshes[0].positions)[0]
    assert_allclose(g, 0.01 * g0, atol=1e-9)
