"""The editor in a real browser: Debian's headless Chromium driven by Playwright, against a loopback viser server.

One server and one browser page are shared by the module; every wait has a timeout.  Skips cleanly when viser,
Playwright's Python package or ``/usr/bin/chromium`` is missing (CI installs them: see docs/editor.md).
"""

from __future__ import annotations

import io
import os
import socket
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from _helpers import (
    BROWSER_TIMEOUT_MS,
    CHROMIUM,
    CHROMIUM_ARGS,
    dismiss_notifications,
    project_to_page,
    require_chromium,
    wait_for,
)

pytest.importorskip("viser")
sync_api = pytest.importorskip("playwright.sync_api")

require_chromium()

from animkit.editor import EditorState  # noqa: E402
from animkit.editor.server import EditorServer  # noqa: E402

pytestmark = pytest.mark.browser

ARGS = CHROMIUM_ARGS
TIMEOUT_MS = BROWSER_TIMEOUT_MS
VIEW = {"width": 1000, "height": 700}


@pytest.fixture(scope="module")
def editor(tmp_path_factory: pytest.TempPathFactory) -> Iterator[EditorServer]:
    st = EditorState.from_default(ik_backend="numpy")
    srv = EditorServer(st, environment_map=False, warm_numba=False, root=tmp_path_factory.mktemp("editor-root"))
    try:
        yield srv
    finally:
        srv.close()


@pytest.fixture(scope="module")
def page(editor: EditorServer) -> Iterator[Any]:
    with sync_api.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=ARGS, headless=True, timeout=TIMEOUT_MS)
        try:
            pg = browser.new_page(viewport=VIEW)
            pg.set_default_timeout(TIMEOUT_MS)
            pg.goto(editor.url, timeout=TIMEOUT_MS)
            pg.wait_for_selector("canvas", timeout=TIMEOUT_MS)
            wait_for(lambda: editor.server.get_clients(), what="the page's websocket")
            client = next(iter(editor.server.get_clients().values()))
            wait_for(lambda: client.camera.image_width > 0, what="the client's camera")
            time.sleep(1.0)  # let the first frames render
            dismiss_notifications(pg)
            yield pg
        finally:
            browser.close()


def _client(editor: EditorServer) -> Any:
    return next(iter(editor.server.get_clients().values()))


def project(editor: EditorServer, page: Any, points: Any) -> np.ndarray:
    """Page pixel coordinates (N, 2) of world points, from the client's camera."""
    return project_to_page(_client(editor).camera, page, points)


def open_folder(page: Any, title: str) -> None:
    """Expand a GUI folder of viser's (the editor's less used folders start collapsed) by clicking its title."""
    first = {"Weight paint": "Paint mode", "Scene properties": "Light", "IK": "Add handle on bone tip",
             "Pose": "Paste mirrored"}[title]
    if page.get_by_text(first, exact=True).first.is_visible():
        return
    page.get_by_text(title, exact=True).first.click()
    wait_for(lambda: page.get_by_text(first, exact=True).first.is_visible(), what=f"the {title} folder")
    time.sleep(0.3)  # the folder's opening animation


def _slider_index(page: Any, label: str) -> int:
    """Index among the page's ``[role=slider]`` elements of the slider labelled ``label``."""
    i = page.evaluate("""label => {
        const sliders = [...document.querySelectorAll('[role=slider]')];
        return sliders.findIndex(s => {
            let el = s;
            for (let k = 0; k < 8 && el; k++, el = el.parentElement) {
                const lab = el.querySelector && el.querySelector('label');
                if (lab) return lab.textContent.trim() === label;
            }
            return false;
        });
    }""", label)
    assert i >= 0, f"no slider labelled {label!r}"
    return int(i)


def canvas_pixels(page: Any) -> np.ndarray:
    from PIL import Image

    png = page.locator("canvas").first.screenshot(timeout=TIMEOUT_MS)
    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=float)


def test_canvas_renders(editor: EditorServer, page: Any) -> None:
    img = canvas_pixels(page)
    assert img.shape[0] > 100 and img.shape[1] > 100
    assert img.std() > 5.0  # not a blank canvas
    # the character (dark, non-grey pixels) is in the picture, not just the grid
    head = project(editor, page, [[0.0, 1.0, 0.0]])[0]
    box = page.locator("canvas").first.bounding_box()
    cx, cy = int(head[0] - box["x"]), int(head[1] - box["y"])
    patch = img[max(cy - 40, 0): cy + 40, max(cx - 20, 0): cx + 20]
    assert (patch.mean(axis=2) < 200).mean() > 0.2


def test_server_bound_to_loopback_only(editor: EditorServer) -> None:
    assert editor.server.get_host() == "127.0.0.1"
    port = editor.port
    listening = []
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        if not os.path.exists(table):
            continue
        for line in Path(table).read_text().splitlines()[1:]:
            f = line.split()
            addr, p = f[1].rsplit(":", 1)
            if int(p, 16) == port and f[3] == "0A":  # LISTEN
                listening.append(addr)
    if listening:
        assert all(a == "0100007F" for a in listening), listening
    # and a connection to another local address is refused
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        try:
            s.connect(("10.255.255.255", 1))
            other = s.getsockname()[0]
        except OSError:
            other = None
    if other and not other.startswith("127."):
        with socket.socket() as c, pytest.raises(OSError):
            c.settimeout(2.0)
            c.connect((other, port))


def test_timeline_slider_changes_pose_between_keys(editor: EditorServer, page: Any) -> None:
    st = editor.state
    with editor.lock:
        b = st.select("forearm_l")
        st.set_kind("linear")
        st.set_frame(0)
        st.set_dof(0, -0.2)
        st.set_key()
        st.set_frame(40)
        st.set_dof(0, -1.4)
        st.set_key()
        st.set_frame(0)
        editor.refresh(gui=True)
    slider = page.locator("[role=slider]").nth(_slider_index(page, "Frame"))
    wait_for(lambda: slider.get_attribute("aria-valuenow") == "0", what="the frame slider at 0")
    track = slider.locator("xpath=..").bounding_box()
    # click a quarter along the track (frames 0..60): the timeline moves to about frame 15
    page.mouse.click(track["x"] + 0.25 * track["width"], track["y"] + track["height"] / 2)
    wait_for(lambda: 5 <= st.frame <= 35, what="the timeline to move")
    time.sleep(0.3)  # the slider may send a second value on release
    with editor.lock:  # the frame callback runs on viser's thread: read a consistent state
        f = st.frame
        want = -0.2 + (f / 40.0) * (-1.2)
        assert st.pose[b, 0] == pytest.approx(want, abs=1e-9)
        assert -1.4 < st.pose[b, 0] < -0.2
        # the mesh sent to the browser follows the pose
        v = st.skinned_vertices()
        sent = editor.view.sent_vertices()  # client skinning: the bind mesh, weights and bone transforms sent
        assert sent is not None and np.allclose(sent, v, atol=1e-5)


def _start_painting(editor: EditorServer, page: Any, radius: float) -> tuple[np.ndarray, int]:
    """Rest pose, chest selected, paint mode on; returns the posed vertices and a front torso vertex."""
    st = editor.state
    with editor.lock:
        st.set_pose(st.skeleton.zero_pose(), np.zeros((st.n_bones, 3)))
        st.select("chest")
        editor.radius_sl.value = radius
        editor.strength_sl.value = 0.9
        editor.refresh(gui=True)
    open_folder(page, "Weight paint")
    page.get_by_text("Paint mode").first.click()
    wait_for(lambda: editor.paint_mode, what="paint mode on")
    v = st.skinned_vertices()
    assert v is not None
    # a front-facing torso vertex, fully visible to the camera (in +z)
    front = np.nonzero((np.abs(v[:, 1] - 1.15) < 0.03) & (np.abs(v[:, 0]) < 0.03))[0]
    return v, int(front[np.argmax(v[front, 2])])


def test_paint_stroke_in_browser(editor: EditorServer, page: Any) -> None:
    st = editor.state
    v, vi = _start_painting(editor, page, radius=0.08)
    w0 = st.bone_weights()
    n0 = editor.updates
    xy = project(editor, page, v[vi: vi + 1])[0]
    page.mouse.click(float(xy[0]), float(xy[1]))
    wait_for(lambda: editor.updates > n0 and not np.array_equal(st.bone_weights(), w0), what="a paint dab")
    w1 = st.bone_weights()
    d = np.linalg.norm(st.model.positions - st.model.positions[vi], axis=1)
    assert (w1 - w0)[d < 0.05].max() > 0.05  # weights grew near the stroke
    np.testing.assert_array_equal(w1[d > 0.3], w0[d > 0.3])  # and nowhere far from it
    np.testing.assert_allclose(np.asarray(st.weights.weights).sum(axis=1), 1.0, atol=1e-9)
    page.get_by_text("Paint mode").first.click()
    wait_for(lambda: not editor.paint_mode, what="paint mode off")


def test_drag_the_brush_paints_a_stroke(editor: EditorServer, page: Any) -> None:
    st = editor.state
    v, vi = _start_painting(editor, page, radius=0.06)
    w_before = st.bone_weights()
    xy = project(editor, page, v[vi: vi + 1])[0]
    page.mouse.click(float(xy[0]), float(xy[1]))  # a dab; the brush cursor jumps there
    wait_for(lambda: not np.array_equal(st.bone_weights(), w_before), what="the first dab")
    wait_for(lambda: np.linalg.norm(np.asarray(editor.brush.position) - v[vi]) < 0.05, what="the brush cursor")
    time.sleep(1.0)  # the cursor reaches the page
    w_dab = st.bone_weights()
    start = np.asarray(editor.brush.position, dtype=float).copy()
    moved = False
    for _attempt in range(4):  # drag the cursor's x arrow to the right, as in the IK drag test
        xy = project(editor, page, [start + np.array([0.3 * 0.15, 0.0, 0.0])])[0]
        page.mouse.move(float(xy[0]), float(xy[1]))
        page.mouse.down()
        for k in range(1, 4):
            page.mouse.move(float(xy[0]) + 12 * k, float(xy[1]))
        page.mouse.up()
        try:
            wait_for(lambda: editor.brush.position[0] > start[0] + 0.02, timeout=6.0, what="the brush to move")
            moved = True
            break
        except AssertionError:
            time.sleep(1.0)
    assert moved, "the brush cursor did not follow the mouse"
    time.sleep(1.0)  # the last updates of the drag
    with editor.lock:
        w_stroke = st.bone_weights()
        end = np.asarray(editor.brush.position, dtype=float)
        pos = st.model.positions
        near_end = np.linalg.norm(pos - pos[int(np.argmin(((st.skinned_vertices() - end) ** 2).sum(1)))], axis=1)
        assert (w_stroke - w_dab)[near_end < 0.03].max() > 0.02  # the stroke painted where the brush went
        np.testing.assert_allclose(np.asarray(st.weights.weights).sum(axis=1), 1.0, atol=1e-9)
        st.undo()  # the whole drag is one undo step
        np.testing.assert_allclose(st.bone_weights(), w_dab, atol=1e-12)
        editor.refresh(gui=True)
    page.get_by_text("Paint mode").first.click()
    wait_for(lambda: not editor.paint_mode, what="paint mode off")


def test_set_key_save_reload(editor: EditorServer, page: Any) -> None:
    st = editor.state
    with editor.lock:
        b = st.select("upper_arm_r")
        st.set_frame(0)
        st.commit()
        st.set_dof(0, -0.5)
        st.commit()
        editor.refresh(gui=True)
    out = editor.root / "edited.glb"  # the browser saves inside the save root only
    page.get_by_role("button", name="Set key").click()
    wait_for(lambda: 0 in st.key_frames(b), what="the key")
    # the "Save as" field, found by its value (viser's labels are not bound to their inputs)
    values = page.eval_on_selector_all("input", "els => els.map(e => e.value)")
    box = page.locator("input").nth(values.index(str(editor.save_path_txt.value)))
    box.fill("edited.glb")
    box.press("Enter")
    wait_for(lambda: editor.save_path_txt.value == "edited.glb", what="the save path")
    page.get_by_role("button", name="Save .glb + clip").click()
    clip_path = editor.root / "edited.clip.json"
    wait_for(lambda: out.exists() and clip_path.exists(), what="the saved files")
    again = EditorState.from_file(clip_path, ik_backend="numpy")
    assert 0 in again.key_frames("upper_arm_r")
    again.set_frame(0)
    assert again.pose[b, 0] == pytest.approx(-0.5)
    from animkit.io import load

    scene = load(out)
    assert scene.skeleton.names == st.skeleton.names
    assert any(c.path.startswith("bones/upper_arm_r/") for c in scene.clips[0].channels)


def test_drag_ik_handle_with_the_mouse(editor: EditorServer, page: Any) -> None:
    st = editor.state
    with editor.lock:
        st.set_pose(st.skeleton.zero_pose(), np.zeros((st.n_bones, 3)))
        st.set_dof(0, -0.7, bone="forearm_l")  # a bent elbow: away from the straight-arm singularity
        st.commit()
        b = st.select("hand_l")
        st.add_handle()
        editor.set_gizmo("translate")  # G: the one active gizmo moves the selected bone's IK target
        editor.refresh(gui=True)
    wait_for(lambda: editor.view.move_target == ("ik", b), what="the handle gizmo")
    time.sleep(1.0)  # the gizmo reaches the page
    target0 = st.handles[b]
    pose0 = st.pose
    tips0 = st.joints_and_tips()[1]
    # grab the gizmo's x arrow near its base and drag it to the right (screen right ~ world +x here); under load
    # the gizmo may not be drawn yet when the mouse goes down: try again a few times
    moved = False
    for _attempt in range(4):
        xy = project(editor, page, [target0 + np.array([0.3 * 0.18, 0.0, 0.0])])[0]
        page.mouse.move(float(xy[0]), float(xy[1]))
        page.mouse.down()
        for k in range(1, 4):  # few moves: each one waits for a software-rendered frame
            page.mouse.move(float(xy[0]) + 10 * k, float(xy[1]))
        page.mouse.up()
        try:
            wait_for(lambda: st.handles[b][0] > target0[0] + 0.01, timeout=6.0, what="the handle to move")
            moved = True
            break
        except AssertionError:
            time.sleep(1.0)
    assert moved, "the IK gizmo did not follow the mouse"
    # let the last updates of the drag arrive
    last = None
    for _ in range(40):
        cur = st.handles[b].copy()
        if last is not None and np.array_equal(cur, last):
            break
        last = cur
        time.sleep(0.1)
    target1 = st.handles[b]
    np.testing.assert_allclose(target1[1:], target0[1:], atol=1e-6)  # the x arrow moves along x only
    assert not np.allclose(st.pose, pose0)  # the rig followed
    loss_before = 0.5 * float(np.sum((tips0[b] - target1) ** 2))  # old pose against the new target
    # the chain (3 bones by default: hand, forearm, upper arm) can fall short of a far drag: within reach, the
    # solve closes the gap; beyond it, the hand stops at the arm's reach (never moving the spine to get there)
    chain = st.ik_chain()
    assert chain == [b, st.bone_index("forearm_l"), st.bone_index("upper_arm_l")]
    shoulder = st.joints_and_tips()[0][chain[-1]]
    reach = sum(float(np.linalg.norm(st.joints_and_tips()[1][c] - st.joints_and_tips()[0][c])) for c in chain)
    short = max(0.0, float(np.linalg.norm(target1 - shoulder)) - reach)
    bound = max(0.01 * loss_before, 2.0 * 0.5 * short ** 2 + 1e-6)
    # the solve of the drag's last target may still be on its way under load: wait for it (bounded)
    wait_for(lambda: st.handle_loss() < bound, timeout=10.0,
             what=f"the IK loss below {bound:.3g}")
    others = np.setdiff1d(np.arange(st.n_bones), chain)
    np.testing.assert_allclose(st.pose[others], pose0[others], atol=1e-12)  # nothing outside the chain moved
    # the whole drag is one undo step
    with editor.lock:
        st.undo()
        np.testing.assert_allclose(st.handles[b], target0)
        st.remove_handle()
        editor.refresh(gui=True)


def test_light_slider_sets_a_keyable_property(editor: EditorServer, page: Any) -> None:
    st = editor.state
    with editor.lock:
        st.set_frame(0)
        editor.refresh(gui=True)
    open_folder(page, "Scene properties")
    light = page.locator("[role=slider]").nth(_slider_index(page, "Light"))  # 0..5
    light.scroll_into_view_if_needed()
    track = light.locator("xpath=..").bounding_box()
    page.mouse.click(track["x"] + 0.8 * track["width"], track["y"] + track["height"] / 2)
    wait_for(lambda: st.property("lights/key/intensity")[0] > 3.0, what="the light intensity")
    assert editor.light.intensity == pytest.approx(float(st.property("lights/key/intensity")[0]))
    zoom_keys = st.property_key_frames("cameras/main/zoom")
    page.get_by_role("button", name="Light", exact=True).first.click()  # "Key: Light" keys that property only
    wait_for(lambda: st.property_key_frames("lights/key/intensity") == [0], what="the property key")
    assert st.property_key_frames("cameras/main/zoom") == zoom_keys


def test_click_on_the_mesh_selects_a_bone(editor: EditorServer, page: Any) -> None:
    st = editor.state
    with editor.lock:
        st.set_pose(st.skeleton.zero_pose(), np.zeros((st.n_bones, 3)))
        st.select("hips")
        editor.paint_mode = False
        editor.refresh(gui=True)
    v = st.skinned_vertices()
    assert v is not None
    shin = st.bone_index("shin_l")
    w = st.bone_weights(shin)
    # the front-most vertex among those bound mostly to the left shin
    cand = np.nonzero(w > 0.95)[0]
    vi = int(cand[np.argmax(v[cand, 2])])
    time.sleep(0.5)
    for _attempt in range(3):
        xy = project(editor, page, v[vi: vi + 1])[0]
        page.mouse.click(float(xy[0]), float(xy[1]))
        try:
            wait_for(lambda: st.selected != st.bone_index("hips"), timeout=6.0, what="a bone selection")
            break
        except AssertionError:
            time.sleep(1.0)
    assert st.skeleton.names[st.selected] in ("shin_l", "thigh_l", "foot_l")
    wait_for(lambda: editor.bone_dd.value == st.skeleton.names[st.selected], what="the dropdown to follow")


def _fill_save_as(editor: EditorServer, page: Any, text: str) -> None:
    values = page.eval_on_selector_all("input", "els => els.map(e => e.value)")
    box = page.locator("input").nth(values.index(str(editor.save_path_txt.value)))
    box.fill(text)
    box.press("Enter")
    wait_for(lambda: editor.save_path_txt.value == text, what="the save path")


def test_failed_save_shows_a_notification_and_stays_dirty(editor: EditorServer, page: Any) -> None:
    st = editor.state
    with editor.lock:
        st.select("upper_arm_l")
        st.set_dof(0, -0.4)
        st.commit()
        editor.refresh(gui=True)
    assert st.dirty
    old = str(editor.save_path_txt.value)
    _fill_save_as(editor, page, "no/such/folder/x.glb")
    page.get_by_role("button", name="Save .glb + clip").click()
    note = page.get_by_text("save failed", exact=False).first
    note.wait_for(state="visible", timeout=TIMEOUT_MS)
    assert "No such file or directory" in note.inner_text()
    assert st.dirty
    # a path out of the save root is refused in the browser too
    _fill_save_as(editor, page, "../escape.glb")
    page.get_by_role("button", name="Save .glb + clip").click()
    page.get_by_text("'..' is not allowed", exact=False).first.wait_for(state="visible", timeout=TIMEOUT_MS)
    assert not (editor.root.parent / "escape.glb").exists()
    _fill_save_as(editor, page, old)


def test_second_tab_is_read_only(editor: EditorServer, page: Any) -> None:
    st = editor.state
    first = editor.editor_client
    context = page.context.browser.new_context(viewport=VIEW)  # a second tab (its own context: same server)
    second = context.new_page()
    try:
        second.set_default_timeout(TIMEOUT_MS)
        second.goto(editor.url, timeout=TIMEOUT_MS)
        second.get_by_text("Another tab", exact=False).first.wait_for(state="visible", timeout=TIMEOUT_MS)
        assert editor.editor_client == first
        with editor.lock:
            st.select("head")
            st.set_frame(0)
            editor.refresh(gui=True)
        keys = st.key_frames("head")
        second.get_by_role("button", name="Set key").click()
        second.get_by_text("changes here are ignored", exact=False).first.wait_for(state="visible",
                                                                                   timeout=TIMEOUT_MS)
        assert st.key_frames("head") == keys
    finally:
        context.close()
    wait_for(lambda: len(editor.server.get_clients()) == 1, what="the second tab to leave")
    assert editor.editor_client == first


def _webgl_attributes(page: Any) -> dict[str, Any]:
    return page.evaluate("""() => {
        const c = [...document.querySelectorAll('canvas')].find(c => c.id !== 'animkit-canvas' && c.width > 0);
        return c.getContext('webgl2').getContextAttributes(); }""")


def test_antialias_auto_is_off_on_software_webgl(editor: EditorServer, page: Any) -> None:
    # headless Chromium with --disable-gpu renders WebGL with SwiftShader: "auto" drops multisampling there
    gl = page.evaluate("animkit.gl")
    assert "swiftshader" in gl["renderer"].lower() and gl["software"] is True
    assert gl["antialias"] is False
    assert _webgl_attributes(page)["antialias"] is False
    # ... and shading "auto" gives the mesh the toon material (about half the cost in software)
    wait_for(lambda: editor._software.get(_client(editor).client_id) is True, what="the page's renderer report")
    assert editor.view.mesh.material == "toon5"


def test_antialias_on_keeps_multisampling(page: Any, tmp_path: Path) -> None:
    st = EditorState.from_default(ik_backend="numpy")
    srv = EditorServer(st, environment_map=False, warm_numba=False, root=tmp_path, antialias="on")
    pg = page.context.browser.new_page(viewport=VIEW)  # the module's browser (one Playwright per thread)
    try:
        pg.goto(srv.url, timeout=TIMEOUT_MS)
        pg.wait_for_function("window.animkit && animkit.gl.antialias !== null", timeout=TIMEOUT_MS)
        assert pg.evaluate("animkit.config") == {"antialias": "on"}
        assert pg.evaluate("animkit.gl.antialias") is True
        assert _webgl_attributes(pg)["antialias"] is True
    finally:
        pg.close()
        srv.close()


def test_empty_background_quad_is_skipped_and_a_background_image_still_shows(editor: EditorServer, page: Any) -> None:
    # viser's background quad discards every pixel without an image: the page leaves it out of the frame
    n0 = page.evaluate("animkit.glStats.backgroundSkipped")
    with editor.lock:
        editor.set_frame(3)
    wait_for(lambda: page.evaluate("animkit.glStats.backgroundSkipped") > n0, what="a frame without the quad")
    box = page.locator("canvas").first.bounding_box()
    corner = (int(box["height"]) - 300, 40)  # above the bottom panel, left of the figure: background only
    before = canvas_pixels(page)[corner]
    green = np.zeros((64, 64, 3), np.uint8)
    green[..., 1] = 255
    try:
        editor.server.scene.set_background_image(green, format="png")
        wait_for(lambda: abs(canvas_pixels(page)[corner] - [0, 255, 0]).max() < 40, what="the background image")
    finally:
        editor.server.scene.set_background_image(None)
    wait_for(lambda: abs(canvas_pixels(page)[corner] - before).max() < 10, what="the background without the image")


def test_a_slider_drag_leaves_out_the_stale_frame_and_draws_the_answer(editor: EditorServer, page: Any) -> None:
    # the frame in which a pose slider moves would redraw the view unchanged while the server's answer is on its
    # way: the page leaves its draws out (the canvas keeps its picture) until the answer arrives
    st = editor.state
    with editor.lock:
        st.set_frame(0)
        editor.select("forearm_l")
    b = st.selected
    slider = page.locator("[role=slider]").nth(_slider_index(page, "Rot x"))
    slider.scroll_into_view_if_needed()
    box = slider.bounding_box()
    x, y = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    held = page.evaluate("animkit.hold.frames")
    start = float(st.doc.pose[b, 0])
    before = canvas_pixels(page)
    page.mouse.move(x, y)
    page.mouse.down()
    for k in range(1, 7):
        page.mouse.move(x - 5 * k, y)
        time.sleep(0.12)
    page.mouse.up()
    wait_for(lambda: float(st.doc.pose[b, 0]) < start - 0.05, what="the dragged joint angle")
    assert page.evaluate("animkit.hold.frames") > held  # stale frames were left out
    assert page.evaluate("animkit.hold.until <= performance.now()")  # ... and the hold ended with the answers
    # the view shows the answer, drawn whole: the forearm moved, the rest of the picture is there
    hand = project(editor, page, [np.asarray(st.joints_and_tips()[1])[b]])[0]
    cbox = page.locator("canvas").first.bounding_box()
    wait_for(lambda: np.abs(canvas_pixels(page) - before).max() > 40, what="the redrawn view")
    after = canvas_pixels(page)
    assert after.std() > 5.0
    cx, cy = int(hand[0] - cbox["x"]), int(hand[1] - cbox["y"])
    assert (after[max(cy - 15, 0): cy + 15, max(cx - 15, 0): cx + 15].mean(axis=2) < 200).mean() > 0.1
    with editor.lock:
        st.undo()
        editor.refresh(gui=True)


def test_drag_the_rotate_gizmo_with_the_mouse(editor: EditorServer, page: Any) -> None:
    # FK with the rotate gizmo (R): grab one of its rings on the shoulder and drag along it
    st = editor.state
    with editor.lock:
        st.set_pose(st.skeleton.zero_pose(), np.zeros((st.n_bones, 3)))
        st.commit()
        b = st.select("upper_arm_l")
        editor.set_gizmo("rotate")
        editor.refresh(gui=True)
    wait_for(lambda: bool(editor.view.fk_gizmo.visible), what="the rotate gizmo")
    time.sleep(1.0)  # the gizmo reaches the page
    pose0 = st.pose.copy()
    lo, hi, _ = st.dof_limits(b)
    centre = project(editor, page, [np.asarray(editor.view.fk_gizmo.position, dtype=float)])[0]
    box = page.locator("canvas").first.bounding_box()
    rotated = False
    for _attempt in range(4):
        img = canvas_pixels(page)
        cx, cy = int(centre[0] - box["x"]), int(centre[1] - box["y"])
        y0, x0 = max(cy - 90, 0), max(cx - 90, 0)
        sub = img[y0: cy + 90, x0: cx + 90]
        ring = (sub[..., 2] > 180) & (sub[..., 0] < 120) & (sub[..., 1] < 190)  # the blue ring's pixels
        ys, xs = np.nonzero(ring)
        assert xs.size > 20, "no ring of the rotate gizmo in the picture"
        k = int(np.argsort(np.hypot(xs + x0 - cx, ys + y0 - cy))[xs.size // 2])  # a pixel along the ring
        px, py = xs[k] + x0 + box["x"], ys[k] + y0 + box["y"]
        r = np.array([px - centre[0], py - centre[1]])
        tangent = np.array([-r[1], r[0]]) / max(float(np.linalg.norm(r)), 1e-6)
        page.mouse.move(float(px), float(py))
        page.mouse.down()
        for s in range(1, 5):
            page.mouse.move(float(px + 8 * s * tangent[0]), float(py + 8 * s * tangent[1]))
        page.mouse.up()
        try:
            wait_for(lambda: np.abs(st.pose[b] - pose0[b]).max() > 0.02, timeout=6.0, what="the joint to turn")
            rotated = True
            break
        except AssertionError:
            time.sleep(1.0)
    assert rotated, "the rotate gizmo did not turn the joint"
    others = np.setdiff1d(np.arange(st.n_bones), [b])
    np.testing.assert_allclose(st.pose[others], pose0[others], atol=1e-12)  # only the selected joint turned
    assert (st.pose[b] >= lo - 1e-9).all() and (st.pose[b] <= hi + 1e-9).all()  # within its limits
    wait_for(lambda: editor.view.dragging is None, what="the end of the drag")
    with editor.lock:  # the drag is one undo step
        st.undo()
        np.testing.assert_allclose(st.pose, pose0, atol=1e-12)
        editor.set_gizmo("none")
        editor.refresh(gui=True)
