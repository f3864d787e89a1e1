"""Test helpers importable from any test module: ``from _helpers import central_difference, DATA``."""

from __future__ import annotations

import contextlib
import os
import shutil
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

DATA = Path(__file__).resolve().parent / "data"
# ../shared beside the checkout (present on CI and developer machines, not in a user's clone)
SHARED = Path(__file__).resolve().parents[2] / "shared" / "data"

# every skinned Khronos sample model: the small ones copied under tests/data, the others from ../shared
SKINNED_GLTF = {
    "CesiumMan": DATA / "gltf/CesiumMan/glTF-Binary/CesiumMan.glb",
    "Fox": DATA / "gltf/Fox/glTF-Binary/Fox.glb",
    "RiggedFigure": DATA / "gltf/RiggedFigure/glTF-Binary/RiggedFigure.glb",
    "RiggedSimple": DATA / "gltf/RiggedSimple/glTF-Binary/RiggedSimple.glb",
    "SimpleSkin": DATA / "gltf/SimpleSkin/glTF-Embedded/SimpleSkin.gltf",
    "BrainStem": SHARED / "gltf/BrainStem/glTF-Binary/BrainStem.glb",
    "RecursiveSkeletons": SHARED / "gltf/RecursiveSkeletons/glTF-Binary/RecursiveSkeletons.glb",
}


def central_difference(f: Callable[[np.ndarray], np.ndarray], x: np.ndarray, h: float = 1e-6) -> np.ndarray:
    """Jacobian of ``f`` at ``x`` by central differences: shape ``f(x).shape + x.shape``."""
    x = np.asarray(x, dtype=float)
    f0 = np.asarray(f(x))
    out = np.empty(f0.shape + x.shape)
    for idx in np.ndindex(x.shape):
        xp = x.copy()
        xm = x.copy()
        xp[idx] += h
        xm[idx] -= h
        out[(..., *idx)] = (np.asarray(f(xp)) - np.asarray(f(xm))) / (2 * h)
    return out


def shared_file(*parts: str) -> Path:
    """Path under ../shared/data, skipping the test when the shared folder is not beside the checkout."""
    p = SHARED.joinpath(*parts)
    if not p.exists():
        pytest.skip(f"shared data not available: {p}")
    return p


def run_cli(*args: object) -> int:
    """Run ``animkit ARGS...`` in-process (arguments turned to strings); returns the exit status."""
    from animkit.cli.main import main

    try:
        main([str(a) for a in args])
    except SystemExit as e:
        return int(e.code or 0)
    return 0


def assert_gltf_clean(*paths: Path) -> None:
    """The Khronos validator reports 0 errors and 0 warnings on every file (skips when it is not installed,
    fails then under ANIMKIT_REQUIRE_GLTF_VALIDATOR=1; see tests/io/test_gltf_export.py)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("_gltf_export_for_helpers",
                                                  Path(__file__).resolve().parent / "io" / "test_gltf_export.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    for p, r in zip(paths, mod.validate(*paths)):
        assert r["issues"]["numErrors"] == 0 and r["issues"]["numWarnings"] == 0, (Path(p).name, mod.problems(r))


def run_cli_captured(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str, str]:
    """Run ``animkit ARGS`` in-process: (exit status, stdout, stderr) read from ``capsys``."""
    from animkit.cli.main import main

    code = 0
    try:
        main(list(args))
    except SystemExit as e:
        code = int(e.code or 0)
    out = capsys.readouterr()
    return code, out.out, out.err


def wait_for(cond: Callable[[], object], timeout: float = 20.0, what: str = "condition") -> object:
    """Poll ``cond`` every 50 ms until it returns something true (returned); fail naming ``what`` after
    ``timeout`` seconds."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        v = cond()
        if v:
            return v
        time.sleep(0.05)
    raise AssertionError(f"timed out after {timeout} s waiting for {what}")


# headless Chromium for the editor's browser tests (Debian's chromium through Playwright, software WebGL)
CHROMIUM = os.environ.get("ANIMKIT_CHROMIUM", "/usr/bin/chromium")
CHROMIUM_ARGS = ["--headless=new", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync",
                 "--enable-unsafe-swiftshader"]
BROWSER_TIMEOUT_MS = 30_000


def require_chromium() -> None:
    """Skip the calling test module when there is no chromium at :data:`CHROMIUM`."""
    if not (os.path.exists(CHROMIUM) or shutil.which(CHROMIUM)):
        pytest.skip(f"no chromium at {CHROMIUM}", allow_module_level=True)


def scipy_bvh_world(data: Any, frames: Any = None) -> tuple[list[Any], np.ndarray, np.ndarray]:
    """An independent BVH forward kinematics by scipy, straight from a read file's channel table
    (``Rotation.from_euler`` in CHANNELS order, degrees; OFFSET + position channels): world rotations (one scipy
    ``Rotation`` of F frames per joint), world positions (F, J, 3) and End Sites (F, E, 3)."""
    from scipy.spatial.transform import Rotation

    table = data.channel_values() if frames is None else data.channel_values()[frames]
    sk = data.skeleton
    col = 0
    R: list[Any] = []
    T: list[Any] = []
    for j in range(sk.n_bones):
        pos = np.zeros((len(table), 3))
        seq, ang = "", []
        for ch in data.channels[j]:
            if ch.endswith("position"):
                pos[:, "XYZ".index(ch[0])] = table[:, col]
            else:
                seq += ch[0]
                ang.append(table[:, col])
            col += 1
        r = Rotation.from_euler(seq, np.stack(ang, -1), degrees=True) if seq else Rotation.identity(len(table))
        t = sk.offsets[j] + pos
        p = sk.parents[j]
        R.append(r if p < 0 else R[p] * r)
        T.append(t if p < 0 else T[p] + R[p].apply(t))
    ends = np.stack([T[p] + R[p].apply(o) for p, o in data.end_sites], 1)
    return R, np.stack(T, 1), ends


def dismiss_notifications(page: Any) -> None:
    """Close the notifications viser shows at the top left of the view (the software-WebGL warning, the
    editing-tab notice): at small page sizes they cover the framed figure that tests click on."""
    for button in page.locator(".mantine-Notification-closeButton").all():
        with contextlib.suppress(Exception):
            button.click(timeout=2000)
    wait_for(lambda: page.locator(".mantine-Notification-root").count() == 0, what="the notifications to close")


def project_to_page(camera: Any, page: Any, points: Any) -> np.ndarray:
    """Page pixel coordinates (N, 2) of world points seen by a viser client's ``camera`` (OpenCV camera frame,
    vertical fov) on the page's 3D canvas."""
    from scipy.spatial.transform import Rotation

    w, x, y, z = np.asarray(camera.wxyz, dtype=float)
    world_from_cam = Rotation.from_quat([x, y, z, w]).as_matrix()
    pc = (np.asarray(points, dtype=float) - np.asarray(camera.position)) @ world_from_cam
    f = 0.5 / np.tan(camera.fov / 2.0)  # vertical fov, in units of the canvas height
    box = page.locator("canvas").first.bounding_box()
    u = 0.5 + f * (pc[:, 0] / pc[:, 2]) * box["height"] / box["width"]
    v = 0.5 + f * (pc[:, 1] / pc[:, 2])
    return np.stack([box["x"] + u * box["width"], box["y"] + v * box["height"]], axis=1)
