"""The editor's page add-on: a script viser's page loads first (keyboard shortcuts, the unsaved-changes warning, the
graph editor and the dope sheet), and the bridge that carries its commands back to the server.

viser 1.1 has no hook for page scripts, keyboard events or a custom channel, so:

* :class:`PageAddon` answers two paths before viser's HTTP handler (behind the Host / Origin guard of
  :mod:`animkit.editor.security`): ``/`` (viser's ``index.html`` with ``<script src="/animkit/editor.js">`` as the
  first element of ``<head>``) and ``/animkit/editor.js`` (``static/editor.js``).  Everything else is viser's.
* Commands travel through one text widget of viser's (label :data:`BRIDGE_LABEL`, hidden by the script): the
  script writes ``{"tab": <random token of the tab>, "cmds": [[id, name, args], ...]}`` into it, which viser sends
  as an ordinary GUI update of that tab (so the one-editing-tab rule holds).  viser drops GUI updates that follow
  each other within 50 ms, so the script resends every command until the server acknowledges its id
  (:class:`Bridge`, acks in the state the server publishes); each id runs once.
* The server publishes its state as JSON in hidden HTML widgets (``data-animkit="anim"``: frame, playing, dirty,
  acks; ``data-animkit="doc"``: the selected bone's curves and every row of the dope sheet), which the script
  watches.
"""

from __future__ import annotations

import gzip
import html
import http
import json
import logging
from collections.abc import Callable
from importlib import resources
from pathlib import Path
from typing import Any

__all__ = ["ADDON_PATH", "BRIDGE_LABEL", "Bridge", "PageAddon", "state_html"]

log = logging.getLogger("animkit.editor")

ADDON_PATH = "/animkit/editor.js"
BRIDGE_LABEL = "animkit-bridge"
_MAX_COMMANDS = 200  # per message: a tab cannot make the server loop for long


def _addon_js() -> bytes:
    return resources.files("animkit.editor").joinpath("static", "editor.js").read_bytes()


def _viser_index() -> bytes:
    import viser

    return (Path(viser.__file__).resolve().parent / "client" / "build" / "index.html").read_bytes()


class PageAddon:
    """Serves viser's page with the editor's script in it, and the script (see the module docstring).

    ``config`` (JSON-serialisable) is set as ``window.animkitConfig`` before the script runs: the page options
    the script needs before viser starts (``antialias``: ``"auto"`` / ``"on"`` / ``"off"``).
    """

    def __init__(self, config: dict[str, Any] | None = None) -> None:
        index = _viser_index()
        tag = f'<script src="{ADDON_PATH}"></script>'.encode()
        i = index.find(b"<head>")
        if i < 0:  # a viser without <head>: the script goes first anyway
            self.index = tag + index
        else:
            self.index = index[: i + 6] + tag + index[i + 6:]
        prefix = "window.animkitConfig = " + json.dumps(dict(config or {}), separators=(",", ":")) + ";\n"
        self.js = prefix.encode() + _addon_js()
        self._gz: dict[str, bytes] = {}

    def handle(self, connection: Any, request: Any) -> Any:
        """A websockets ``Response`` for ``/`` and :data:`ADDON_PATH`, None for every other request."""
        if "websocket" in ",".join(request.headers.get_all("Upgrade")).lower():
            return None
        path = request.path.partition("?")[0]
        if path in ("/", "/index.html"):
            body, mime = self.index, "text/html; charset=utf-8"
        elif path == ADDON_PATH:
            body, mime = self.js, "application/javascript; charset=utf-8"
        else:
            return None
        from websockets.datastructures import Headers
        from websockets.http11 import Response

        gz = "gzip" in request.headers.get("Accept-Encoding", "")
        if gz:
            if path not in self._gz:
                self._gz[path] = gzip.compress(body, compresslevel=6)
            body = self._gz[path]
        headers = Headers(**{"Content-Type": mime, "Content-Length": str(len(body)),
                             "Content-Encoding": "gzip" if gz else "identity", "Cache-Control": "no-cache"})
        return Response(int(http.HTTPStatus.OK), "OK", headers, body)


class Bridge:
    """Runs the script's commands once each, in order, per tab.

    ``handlers`` maps a command name to ``fn(client, args)``; ``run(client, text)`` parses one bridge value and
    calls the new commands; ``acks`` (tab token -> last id run) goes back to the page in the published state.
    """

    def __init__(self, handlers: dict[str, Callable[[Any, dict[str, Any]], None]],
                 on_error: Callable[[Any, Exception], None]) -> None:
        self.handlers = handlers
        self.on_error = on_error
        self.acks: dict[str, int] = {}
        self.log: list[tuple[str, dict[str, Any]]] = []  # every command run (name, args), for tests

    def run(self, client: Any, text: str) -> int:
        """Run the commands of one bridge value that were not run yet; returns how many ran."""
        try:
            msg = json.loads(text)
        except ValueError:
            return 0  # the widget's initial value, or garbage from a tab: nothing to run
        if not isinstance(msg, dict) or not isinstance(msg.get("tab"), str) or not isinstance(msg.get("cmds"), list):
            return 0
        tab = msg["tab"][:64]
        last = self.acks.get(tab, 0)
        ran = 0
        for item in msg["cmds"][:_MAX_COMMANDS]:
            if not (isinstance(item, list) and len(item) == 3 and isinstance(item[0], int)
                    and isinstance(item[1], str) and isinstance(item[2], dict)):
                continue
            cid, name, args = item
            if cid <= last:
                continue
            last = cid
            self.acks[tab] = cid
            fn = self.handlers.get(name)
            if fn is None:
                log.warning("animkit editor: unknown page command %r", name[:40])
                continue
            self.log.append((name, args))
            del self.log[:-500]
            try:
                fn(client, args)
            except Exception as err:  # reported to the tab; the next commands still run
                self.on_error(client, err)
            ran += 1
        if len(self.acks) > 100:  # tabs long gone
            for k in list(self.acks)[:-100]:
                del self.acks[k]
        return ran


def state_html(kind: str, data: Any) -> str:
    """A hidden element carrying ``data`` as JSON for the page script (``data-animkit=kind``)."""
    text = json.dumps(data, separators=(",", ":"), allow_nan=False)
    return f'<div hidden data-animkit="{html.escape(kind)}">{html.escape(text, quote=False)}</div>'
