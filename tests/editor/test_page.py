"""The editor page's own script (``animkit/editor/static/editor.js``) in a real browser, with real keys and mouse:
keyboard shortcuts, the loop toggle, the unsaved-changes warning, framing the figure, the graph editor (a key and a
tangent dragged) and the dope sheet (keys moved, copied, pasted, deleted).

Headless Chromium through Playwright (see tests/editor/test_browser.py); skips without viser, Playwright or
``/usr/bin/chromium``.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest

from _helpers import BROWSER_TIMEOUT_MS, CHROMIUM, CHROMIUM_ARGS, project_to_page, require_chromium, wait_for

pytest.importorskip("viser")
sync_api = pytest.importorskip("playwright.sync_api")

require_chromium()

from animkit.editor import EditorState  # noqa: E402
from animkit.editor.server import EditorServer  # noqa: E402

pytestmark = pytest.mark.browser

ARGS = CHROMIUM_ARGS
TIMEOUT_MS = BROWSER_TIMEOUT_MS
VIEW = {"width": 1280, "height": 800}


@pytest.fixture(scope="module")
def editor(tmp_path_factory: pytest.TempPathFactory) -> Iterator[EditorServer]:
    st = EditorState.from_default(ik_backend="numpy")
    srv = EditorServer(st, environment_map=False, warm_numba=False, root=tmp_path_factory.mktemp("page-root"))
    try:
        yield srv
    finally:
        srv.close()


@pytest.fixture(scope="module")
def browser(editor: EditorServer) -> Iterator[Any]:
    with sync_api.sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=ARGS, headless=True, timeout=TIMEOUT_MS)
        try:
            yield b
        finally:
            b.close()


def _open(editor: EditorServer, browser: Any) -> Any:
    pg = browser.new_page(viewport=VIEW)
    pg.set_default_timeout(TIMEOUT_MS)
    pg.goto(editor.url, timeout=TIMEOUT_MS)
    pg.wait_for_selector("canvas", timeout=TIMEOUT_MS)
    pg.wait_for_function("window.animkit && window.animkit.anim && window.animkit.doc", timeout=TIMEOUT_MS)
    return pg


@pytest.fixture(scope="module")
def page(editor: EditorServer, browser: Any) -> Iterator[Any]:
    pg = _open(editor, browser)
    wait_for(lambda: editor.server.get_clients(), what="the page's websocket")
    client = _client(editor)
    wait_for(lambda: client.camera.image_width > 0, what="the client's camera")
    time.sleep(1.0)
    yield pg
    pg.close()


def _client(editor: EditorServer) -> Any:
    return editor.server.get_clients()[editor.editor_client]


def project(editor: EditorServer, page: Any, points: Any) -> np.ndarray:
    """Page pixel coordinates (N, 2) of world points, from the client's camera."""
    return project_to_page(_client(editor).camera, page, points)


def press(page: Any, key: str) -> None:
    """A key press on the page (nothing focused: the shortcuts never fire while typing in a field)."""
    page.evaluate("document.activeElement && document.activeElement.blur && document.activeElement.blur()")
    page.keyboard.press(key)


def drag(page: Any, a: Any, b: Any, steps: int = 6) -> None:
    page.mouse.move(float(a[0]), float(a[1]))
    page.mouse.down()
    for k in range(1, steps + 1):
        t = k / steps
        page.mouse.move(float(a[0] + t * (b[0] - a[0])), float(a[1] + t * (b[1] - a[1])))
        time.sleep(0.03)
    page.mouse.up()


def _doc_ready(page: Any, bone: str, n_keys: int) -> bool:
    return bool(page.evaluate("([b, n]) => !!(animkit.doc && animkit.doc.bone === b && animkit.doc.comps.length && "
                              "animkit.doc.comps[0].keys.length === n)", [bone, n_keys]))


def _reset(editor: EditorServer) -> None:
    st = editor.state
    st.playing = False
    for j in range(st.n_bones):
        if st.key_frames(j):
            st.clear_all(j)
    st.set_pose(st.skeleton.zero_pose(), np.zeros((st.n_bones, 3)))
    st.set_frame(0)
    st.commit()


def _forearm_keys(editor: EditorServer) -> int:
    """A reset document with the left forearm selected and keyed at frames 0, 20, 40 (-0.3, -1.0, -0.5 rad)."""
    st = editor.state
    _reset(editor)
    b = st.select("forearm_l")
    for f, v in ((0, -0.3), (20, -1.0), (40, -0.5)):
        st.set_frame(f)
        st.set_dof(0, v)
        st.set_key()
    return b


def test_the_figure_is_framed_on_load_and_on_request(editor: EditorServer, page: Any) -> None:
    st = editor.state
    joints, tips = st.joints_and_tips()
    pts = np.concatenate([joints, tips])
    box = page.locator("canvas").first.bounding_box()
    # the part of the view the panels leave uncovered: above the bottom panel, left of viser's side panel
    bottom = page.locator("#animkit-panel").bounding_box()["y"]
    right = page.evaluate("""() => { const el = [...document.querySelectorAll('div')].find(d =>
        d.textContent.startsWith('animkit editor') && d.getBoundingClientRect().width > 200);
        return el.getBoundingClientRect().left; }""")
    assert box["y"] < bottom < box["y"] + box["height"] and box["x"] < right < box["x"] + box["width"]

    def framed(tall_at_least: float = 0.5) -> bool:
        xy = project(editor, page, pts)
        inside = (xy[:, 0] > box["x"]) & (xy[:, 0] < right) & (xy[:, 1] > box["y"]) & (xy[:, 1] < bottom)
        tall = (xy[:, 1].max() - xy[:, 1].min()) / (bottom - box["y"])
        middle = 0.5 * (xy[:, 0].min() + xy[:, 0].max()), 0.5 * (xy[:, 1].min() + xy[:, 1].max())
        centred = (abs(middle[0] - 0.5 * (box["x"] + right)) < 0.1 * (right - box["x"])
                   and abs(middle[1] - 0.5 * (box["y"] + bottom)) < 0.1 * (bottom - box["y"]))
        return bool(inside.all() and tall > tall_at_least and centred)

    wait_for(framed, what="the figure framed on load")  # the page reports its panels; that frames its view
    cam = _client(editor).camera
    cam.position = (30.0, 40.0, 60.0)  # far away: the figure is a dot
    cam.look_at = (20.0, 0.0, 0.0)
    wait_for(lambda: not framed(), what="the view to move away")
    press(page, "Home")  # keeps the view's direction (from high above here: the figure looks shorter)
    wait_for(lambda: framed(0.3), what="Home to frame the figure")
    # looking through the animated camera puts the view at its eye, looking at its target
    with editor.lock:
        editor.look_through_camera()
    want = st.camera_at(aspect=box["width"] / box["height"])

    def through() -> bool:
        c = _client(editor).camera
        look = np.asarray(c.look_at, float) - np.asarray(c.position, float)
        aim = np.asarray(want.target, float) - np.asarray(want.eye, float)
        return bool(np.allclose(c.position, want.eye, atol=1e-3)
                    and np.dot(look, aim) / (np.linalg.norm(look) * np.linalg.norm(aim)) > 0.9999)

    wait_for(through, what="the view through the animated camera")
    press(page, "Home")


def test_keyboard_shortcuts(editor: EditorServer, page: Any) -> None:
    st = editor.state
    with editor.lock:
        _reset(editor)
        b = st.select("forearm_l")
        st.set_kind("linear")
        st.set_frame(0)
        st.set_dof(0, -0.2)
        st.set_key()
        st.set_frame(20)
        st.set_dof(0, -1.0)
        st.set_key()
        st.set_frame(10)
        st.set_dof(0, -0.5)
        st.commit()
        editor.refresh(gui=True)
    press(page, "i")  # insert a key
    wait_for(lambda: 10 in st.key_frames(b), what="I to key the bone")
    assert st.track(b).row(10)[0] == pytest.approx(-0.5)
    press(page, "Alt+i")  # clear it
    wait_for(lambda: 10 not in st.key_frames(b), what="Alt+I to clear the key")
    press(page, "Control+z")
    wait_for(lambda: 10 in st.key_frames(b), what="Ctrl+Z to undo")
    press(page, "Control+Shift+z")
    wait_for(lambda: 10 not in st.key_frames(b), what="Ctrl+Shift+Z to redo")
    press(page, "ArrowRight")
    wait_for(lambda: st.frame == 11, what="Right to step a frame")
    press(page, "ArrowLeft")
    press(page, "ArrowLeft")
    wait_for(lambda: st.frame == 9, what="Left to step back")
    press(page, "ArrowUp")  # next key
    wait_for(lambda: st.frame == 20, what="Up to jump to the next key")
    # the frame is set before the pose is sampled there (the page's command thread): read it once it is
    wait_for(lambda: st.pose[b, 0] == pytest.approx(-1.0), timeout=5.0, what="the pose at the next key (-1.0)")
    press(page, "ArrowDown")  # previous key
    wait_for(lambda: st.frame == 0, what="Down to jump to the previous key")
    press(page, "r")
    wait_for(lambda: editor.view.mode == "rotate" and editor.view.fk_gizmo.visible, what="R: the rotate gizmo")
    press(page, "Escape")
    wait_for(lambda: editor.view.mode == "none" and not editor.view.fk_gizmo.visible, what="Esc: no gizmo")
    with editor.lock:
        editor.select("hips")
    press(page, "g")  # the hips are the root: G moves them
    wait_for(lambda: editor.view.move_target == ("root", st.bone_index("hips")) and editor.view.move_gizmo.visible,
             what="G: the translate gizmo on the root")
    press(page, "Escape")
    f0 = st.frame
    press(page, "Space")
    wait_for(lambda: st.playing, what="Space to play")
    wait_for(lambda: st.frame != f0, what="the timeline to run")
    press(page, "Space")
    wait_for(lambda: not st.playing, what="Space to pause")
    # typing in a field is not a shortcut
    values = page.eval_on_selector_all("input", "els => els.map(e => e.value)")
    field = page.locator("input").nth(values.index(str(editor.save_path_txt.value)))
    n = len(st.key_frames(st.bone_index("hips")))
    field.focus()
    page.keyboard.press("i")
    time.sleep(0.5)
    assert len(st.key_frames(st.bone_index("hips"))) == n
    field.press("Backspace")


def test_loop_toggle(editor: EditorServer, page: Any) -> None:
    st = editor.state
    with editor.lock:
        _reset(editor)
        st.set_frame(st.end - 4)
        editor.refresh(gui=True)
    assert editor.loop
    page.get_by_text("Loop", exact=True).first.click()
    wait_for(lambda: not editor.loop, what="the loop toggle off")
    press(page, "Space")
    wait_for(lambda: not st.playing and st.frame == st.end, what="playback to stop at the last frame")
    page.get_by_text("Loop", exact=True).first.click()
    wait_for(lambda: editor.loop, what="the loop toggle on")
    with editor.lock:
        st.set_frame(st.end - 2)
        editor.refresh(gui=False)
    seen: list[int] = []
    press(page, "Space")
    wait_for(lambda: seen.append(st.frame) or (st.playing and st.frame < st.end - 4), what="playback to wrap")
    press(page, "Space")
    wait_for(lambda: not st.playing, what="pause")
    assert st.end in seen or max(seen) >= st.end - 2


def test_unsaved_changes_warn_when_the_tab_closes(editor: EditorServer, page: Any) -> None:
    """The page's ``beforeunload`` handler asks to stay while the document is dirty, and not once it is saved.

    (This headless Chromium under Playwright shows no beforeunload dialog even for a plain page that asks for
    one, so the test dispatches the event to the page's listeners and reads whether they cancelled it.)"""
    st = editor.state
    asks = ("() => { const e = new Event('beforeunload', {cancelable: true}); window.dispatchEvent(e); "
            "return e.defaultPrevented; }")
    with editor.lock:
        st.set_dof(0, -0.3, bone="forearm_r")
        st.commit()
        editor.refresh(gui=True)
    assert st.dirty
    page.wait_for_function("animkit.anim.dirty === true", timeout=TIMEOUT_MS)
    assert page.evaluate(asks) is True
    page.get_by_role("button", name="Save .glb + clip").click()
    wait_for(lambda: not st.dirty, what="the save")
    page.wait_for_function("animkit.anim.dirty === false", timeout=TIMEOUT_MS)
    assert page.evaluate(asks) is False


def test_graph_editor_drags_a_key_and_a_tangent(editor: EditorServer, page: Any) -> None:
    from scipy.interpolate import CubicHermiteSpline

    st = editor.state
    with editor.lock:
        b = _forearm_keys(editor)
        st.set_kind("hermite")
        st.commit()
        editor.refresh(gui=True)
    page.locator("[data-animkit='Graph']").click()
    wait_for(lambda: _doc_ready(page, "forearm_l", 3), what="the graph of forearm_l")
    wait_for(lambda: page.evaluate("animkit.doc.tangents"), what="tangent handles (hermite)")
    # drag the middle key 40 px up: its value rises by 40 px of the value axis, its frame stays
    a = [round(c) for c in page.evaluate("animkit.where.key(0, 20)")]
    want = -1.0 + (page.evaluate("([x, y]) => animkit.where.graph(x, y)[1]", [a[0], a[1] - 40])
                   - page.evaluate("([x, y]) => animkit.where.graph(x, y)[1]", a))
    assert want > -1.0
    drag(page, a, (a[0], a[1] - 40))
    wait_for(lambda: abs(st.track(b).row(20)[0] - want) < 1e-6, what="the key to move")
    assert st.key_frames(b) == [0, 20, 40]
    # its tangent handles are shown: drag the out handle; both sides take the new slope (value units per frame)
    wait_for(lambda: page.evaluate("animkit.where.key(0, 20)") is not None, what="the moved key drawn")
    time.sleep(0.3)
    h = [round(c) for c in page.evaluate("animkit.where.handle(0, 20, 'out')")]  # mouse events: whole pixels
    target = (h[0], h[1] - 30)
    page.mouse.move(float(h[0]), float(h[1]))
    page.mouse.down()
    for k in range(1, 7):
        page.mouse.move(float(h[0]), float(h[1] - 5 * k))
        time.sleep(0.03)
    # the slope the handle shows under the mouse, on the value axis as drawn during the drag (it holds still)
    fr, val = page.evaluate("([x, y]) => animkit.where.graph(x, y)", list(target))
    page.mouse.up()
    slope = (val - want) / (fr - 20)
    assert slope > 0
    wait_for(lambda: abs(st.key_tangents(20, b)[1][0] - slope) < 1e-6, what="the tangent to follow")
    assert st.key_tangents(20, b)[0][0] == pytest.approx(slope)
    # the curve is the cubic Hermite through the keys with their tangents (scipy as the reference)
    tr = st.track(b)
    tin, tout = tr.in_tangents[:, 0], tr.out_tangents[:, 0]
    np.testing.assert_allclose(tin, tout)
    ref = CubicHermiteSpline(tr.frames.astype(float), tr.values[:, 0], tout)
    frames = np.arange(0, 41, dtype=float)
    lo, hi, _ = st.dof_limits(b)
    np.testing.assert_allclose(st.curve(b, frames)[1][:, 0], np.clip(ref(frames), lo[0], hi[0]), atol=1e-9)
    # the x axis in seconds (Frames / s)
    page.locator("[data-animkit='Frames / s']").click()
    assert page.evaluate("animkit.units") == "seconds"
    page.locator("[data-animkit='Frames / s']").click()
    assert page.evaluate("animkit.units") == "frames"
    # a bone whose first key comes late draws its held value from the first frame on, not a blank graph
    with editor.lock:
        st.select("forearm_r")
        st.set_kind("linear")
        for f, v in ((10, -0.4), (30, -0.9)):
            st.set_frame(f)
            st.set_dof(0, v)
            st.set_key()
        st.commit()
        editor.refresh(gui=True)
    wait_for(lambda: _doc_ready(page, "forearm_r", 2), what="the graph of forearm_r")
    samples = page.evaluate("animkit.doc.comps[0].samples")
    assert samples[0] == pytest.approx(-0.4) and samples[10] == pytest.approx(-0.4)
    assert samples[20] == pytest.approx(-0.65)


def test_dope_sheet_moves_copies_pastes_and_deletes_keys(editor: EditorServer, page: Any) -> None:
    st = editor.state
    with editor.lock:
        b = _forearm_keys(editor)
        st.set_frame(20)
        st.set_key("upper_arm_l")
        st.commit()
        editor.refresh(gui=True)
    page.locator("[data-animkit='Dope sheet']").click()
    wait_for(lambda: page.evaluate("animkit.view") == "dope", what="the dope sheet")
    wait_for(lambda: page.evaluate("animkit.where.dope('upper_arm_l', 20)") is not None, what="the dope rows")
    # drag forearm_l's key at 40 five frames right
    a = page.evaluate("animkit.where.dope('forearm_l', 40)")
    c = page.evaluate("animkit.where.dope('forearm_l', 45)")
    row40 = st.track(b).row(40).copy()
    drag(page, a, c)
    wait_for(lambda: st.key_frames(b) == [0, 20, 45], what="the key to move to frame 45")
    np.testing.assert_array_equal(st.track(b).row(45), row40)
    # it stays selected: copy it, paste it at frame 50
    press(page, "Control+c")
    time.sleep(0.3)
    with editor.lock:
        editor.set_frame(50)
    press(page, "Control+v")
    wait_for(lambda: st.key_frames(b) == [0, 20, 45, 50], what="the pasted key")
    np.testing.assert_array_equal(st.track(b).row(50), row40)
    # shift-click selects a second key; Delete removes both
    time.sleep(0.3)
    p50 = page.evaluate("animkit.where.dope('forearm_l', 50)")
    page.mouse.click(float(p50[0]), float(p50[1]))
    up = page.evaluate("animkit.where.dope('upper_arm_l', 20)")
    page.keyboard.down("Shift")
    page.mouse.click(float(up[0]), float(up[1]))
    page.keyboard.up("Shift")
    assert sorted(map(tuple, page.evaluate("animkit.keySel"))) == [("forearm_l", 50), ("upper_arm_l", 20)]
    press(page, "Delete")
    wait_for(lambda: st.key_frames(b) == [0, 20, 45] and st.key_frames("upper_arm_l") == [],
             what="Delete to remove the selected keys")
    press(page, "Control+z")
    wait_for(lambda: st.key_frames(b) == [0, 20, 45, 50] and st.key_frames("upper_arm_l") == [20],
             what="one undo to bring both back")
    page.locator("[data-animkit='Graph']").click()
