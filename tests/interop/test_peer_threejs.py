"""three.js (r187: GLTFLoader, BVHLoader, the KHR_animation_pointer plugin) reads animkit's files as animkit does.

Runs in headless chromium through Playwright's Python package (Debian's /usr/bin/chromium; never a downloaded
browser), with three.js from ``tools/threejs`` (``npm ci --prefix tools/threejs``); the page and the files are
served from memory by a Playwright route (no network).  Skips when Playwright, chromium or the npm packages are
missing.  Measured: joint world positions (glTF nodes, BVH bones), skinned vertices, and the keyed light, camera and
material values of ``demo.glb``, against animkit's own bake at the same times.
"""

from __future__ import annotations

import json
import os
import shutil
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from _helpers import DATA, SHARED, run_cli

ROOT = Path(__file__).resolve().parents[2]
TOOL = ROOT / "tools" / "threejs"
CHROMIUM = Path("/usr/bin/chromium")
CMU = DATA / "bvh" / "cmu_02_01.bvh"
FOX = DATA / "gltf" / "Fox" / "glTF-Binary" / "Fox.glb"
CESIUM = SHARED / "gltf" / "CesiumMan" / "glTF-Binary" / "CesiumMan.glb"

def _missing() -> str | None:
    import importlib.util

    if importlib.util.find_spec("playwright") is None:
        return "Playwright's Python package is not installed"
    if not (TOOL / "node_modules" / "three" / "build" / "three.module.js").exists():
        return f"three.js is not installed (npm ci --prefix {TOOL})"
    if not CHROMIUM.exists() and shutil.which("chromium") is None:
        return "chromium is not installed"
    return None


if _missing() is not None:
    if os.environ.get("ANIMKIT_REQUIRE_THREEJS") == "1":  # CI installed it: these tests must run
        raise RuntimeError(f"ANIMKIT_REQUIRE_THREEJS=1 but {_missing()}")
    pytest.skip(str(_missing()), allow_module_level=True)
from playwright import sync_api  # noqa: E402


class Page:
    """One chromium page with the probe loaded; files are served from ``self.files`` (name -> bytes)."""

    def __init__(self, page: Any) -> None:
        self.page = page
        self.files: dict[str, bytes] = {}

    def gltf(self, path: Path, clip: str | None, times: Any, vertex_ids: Any = ()) -> dict[str, Any]:
        self.files[path.name] = path.read_bytes()
        res: dict[str, Any] = self.page.evaluate(
            "([u, c, t, v]) => probeGltf(u, c, t, v)",
            [f"/file/{path.name}", clip, [float(x) for x in times], [int(i) for i in vertex_ids]])
        return res

    def bvh(self, path: Path, times: Any) -> dict[str, Any]:
        self.files[path.name] = path.read_bytes()
        res: dict[str, Any] = self.page.evaluate("([u, t]) => probeBvh(u, t)",
                                                 [f"/file/{path.name}", [float(x) for x in times]])
        return res


@pytest.fixture(scope="module")
def three() -> Iterator[Page]:
    exe = str(CHROMIUM) if CHROMIUM.exists() else shutil.which("chromium")
    with sync_api.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=exe, args=["--headless=new", "--no-sandbox", "--disable-gpu",
                                                               "--enable-unsafe-swiftshader"])
        page = browser.new_page()
        holder = Page(page)
        mods = TOOL / "node_modules"
        roots = {"/three/": mods / "three", "/pointer/": mods / "@needle-tools" / "three-animation-pointer"}

        def serve(route: Any) -> None:
            path = route.request.url.split("animkit.test", 1)[1].split("?")[0]
            if path == "/index.html":
                route.fulfill(body=(TOOL / "probe.html").read_text(), content_type="text/html")
                return
            if path.startswith("/file/"):
                route.fulfill(body=holder.files[path[len("/file/"):]], content_type="application/octet-stream")
                return
            for prefix, base in roots.items():
                if path.startswith(prefix):
                    f = (base / path[len(prefix):]).resolve()
                    if f.is_file() and base.resolve() in f.parents:
                        route.fulfill(body=f.read_bytes(), content_type="text/javascript")
                        return
            route.fulfill(status=404, body="not found")

        page.route("http://animkit.test/**", serve)
        page.goto("http://animkit.test/index.html")
        page.wait_for_function("window.probeReady === true", timeout=30_000)
        yield holder
        browser.close()


def _ours_gltf(path: Path, clip: str | None, times: Any) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    from animkit.io.gltf import bake, read_gltf

    doc = read_gltf(path)
    b = bake(doc, clip, times=times)
    return b["node_world"][..., :3, 3], b


def _node_error(res: dict[str, Any], ours: np.ndarray) -> float:
    err = 0.0
    for f, frame in enumerate(res["frames"]):
        for n, p in frame["nodes"].items():
            err = max(err, float(np.linalg.norm(np.asarray(p) - ours[f, int(n)])))
    return err


@pytest.mark.parametrize("model,clip", [(FOX, "Walk"), (CESIUM, None)])
def test_glb_round_trip_reads_the_same_in_threejs(three: Page, tmp_path: Path, model: Path, clip: str | None
                                                 ) -> None:
    """animkit's glb -> glb copy: three.js's joint and skinned-vertex positions equal animkit's bake."""
    if not model.exists():
        pytest.skip(f"{model.name} not available")
    out = tmp_path / f"{model.stem}_copy.glb"
    assert run_cli("convert", model, out) == 0
    from animkit.io.gltf import read_gltf

    doc = read_gltf(out)
    name = clip or doc.animations[0].name
    times = np.linspace(0, doc.animations[doc.animation_index(name)].duration, 7)
    res = three.gltf(out, name, times, range(0, 2000, 7))
    ours, b = _ours_gltf(out, name, times)
    size = float(np.ptp(ours.reshape(-1, 3), axis=0).max())
    joint_err = _node_error(res, ours)
    key = next(k for k in b if k.startswith("vertices"))
    ids = [i for i in range(0, 2000, 7) if i < b[key].shape[1]]
    vert_err = max(float(np.linalg.norm(np.asarray(fr["vertices"][0]) - b[key][f, ids], axis=-1).max())
                   for f, fr in enumerate(res["frames"]))
    print(f"three.js vs animkit on {model.name} copy: joints {joint_err / size:.2e}, vertices {vert_err / size:.2e} "
          f"of the {size:.4g}-unit size")
    assert joint_err < 1e-5 * size and vert_err < 1e-5 * size


@pytest.mark.parametrize("source", ["cmu", "fox"])
def test_bvh_written_by_animkit_reads_the_same_in_threejs(three: Page, tmp_path: Path, source: str) -> None:
    """three.js adds position channels to OFFSET; animkit's BVH reads the same joints as animkit's own bake."""
    from animkit.io.bvh import read_bvh
    from animkit.rig import forward_kinematics

    out = tmp_path / f"{source}.bvh"
    if source == "cmu":
        assert run_cli("convert", CMU, tmp_path / "c.glb") == 0
        assert run_cli("convert", tmp_path / "c.glb", out) == 0
    else:
        assert run_cli("convert", FOX, out, "--animation", "Walk") == 0
    d = read_bvh(out)
    times = d.motion.times[:: max(1, d.motion.n_frames // 8)]
    res = three.bvh(out, times)
    idx = np.rint(times / d.motion.frame_time).astype(int)
    fk = forward_kinematics(d.skeleton, d.motion.rotations[idx],
                            None if d.motion.translations is None else d.motion.translations[idx])
    names = res["names"]
    got = np.asarray(res["frames"])
    sel = [names.index(n) for n in d.skeleton.names]
    size = float(np.ptp(fk.positions.reshape(-1, 3), axis=0).max())
    err = float(np.linalg.norm(got[:, sel] - fk.positions, axis=-1).max())
    print(f"three.js BVHLoader vs animkit on {source}.bvh: {err / size:.2e} of the {size:.4g}-unit size")
    assert err < 1e-5 * size


def test_demo_glb_keyed_light_camera_colour_in_threejs(three: Page, tmp_path: Path) -> None:
    """The demo's keyed light intensity, camera zoom (yfov) and knob colour play in three.js as animkit keyed them."""
    from animkit.demo import run_demo
    from animkit.demo.scenario import KNOB_COLOR, LIGHT, ZOOM

    r = run_demo(tmp_path / "demo", frames=12, size=(64, 48), progress=False)
    glb = r.files["glb"]
    from animkit.io.gltf import read_gltf

    doc = read_gltf(glb)
    times = r.times[::3]
    res = three.gltf(glb, "demo", times)
    keyed = {c.path: c for c in r.extras["clip"].channels}
    light = np.array([fr["lights"]["key"]["intensity"] for fr in res["frames"]])
    fov = np.deg2rad([fr["cameras"]["main"]["fov"] for fr in res["frames"]])
    knob = np.array([fr["materials"]["knob"]["color"][:3] for fr in res["frames"]])
    yfov0 = doc.cameras[0].yfov
    zoom = np.tan(yfov0 / 2) / np.tan(fov / 2)
    e_light = float(np.abs(light - keyed[LIGHT].sample(times)).max())
    e_zoom = float(np.abs(zoom - keyed[ZOOM].sample(times)).max())
    e_knob = float(np.abs(knob - keyed[KNOB_COLOR].sample(times)).max())
    print(f"three.js vs the demo's keys: light {e_light:.2e}, zoom {e_zoom:.2e}, knob colour {e_knob:.2e}")
    assert e_light < 1e-5 and e_zoom < 1e-4 and e_knob < 1e-5
    json.dumps(res["animations"])  # the probe returned plain data
