"""The editor's guards: which requests viser's server answers, and where the browser may make it write.

Threat model (``docs/editor.md``, "Security model"): the editor serves on loopback without authentication, so the
danger is any web page the user visits.  Such a page can make the browser send requests to
``http://127.0.0.1:PORT`` and open WebSockets to it, and by DNS rebinding (a name of the attacker's that first
resolves to the attacker's server, then to 127.0.0.1) read the answers as if same-origin.  The guards:

* :class:`RequestPolicy` answers only requests whose ``Host`` names this machine (``localhost``, a loopback
  address, the address bound or, when bound beyond loopback, an IP literal or this host's name): a rebinding
  attack always carries the attacker's name in ``Host``, which a page cannot change.  Others get
  ``421 Misdirected Request``.  A WebSocket upgrade must also carry ``Origin: http://<that Host>``, the origin of
  the editor's own page as the browser saw it (so SSH port forwarding works): another site's page, or one on
  another local port, gets ``403 Forbidden``.  Every answer carries ``X-Frame-Options: DENY`` and
  ``Content-Security-Policy: frame-ancestors 'none'`` (no clickjacking through a frame).
* :func:`install_request_guard` puts the policy in front of viser's HTTP handler.  viser 1.1 has no hook for
  this: it serves through ``websockets.asyncio.server.serve(..., process_request=...)`` from its own thread;
  while the editor's :class:`viser.ViserServer` is being created (under a lock, a fraction of a second), that
  ``serve`` is replaced by a wrapper that puts the policy before viser's ``process_request``, for that call only.
  If viser stops calling it that way, the editor refuses to start rather than serve unguarded.
* :func:`confine_path` keeps the "Save as" path (and the preview GIF) inside the save root: relative paths
  (``EditorServer.confine`` turns an absolute path that lies inside the root into one), no ``..``, and the file
  (after resolving symlinks) must be inside the root, resolved too.
"""

from __future__ import annotations

import contextlib
import http
import inspect
import ipaddress
import logging
import os
import socket
import threading
from collections.abc import Iterable, Iterator
from pathlib import Path, PurePosixPath, PureWindowsPath
from typing import Any

from ..errors import AnimkitError, InvalidInputError

__all__ = ["GuardError", "RequestPolicy", "confine_path", "install_request_guard"]

log = logging.getLogger("animkit.editor")

_HARDENING = {
    "X-Frame-Options": "DENY",
    "Content-Security-Policy": "frame-ancestors 'none'",
    "X-Content-Type-Options": "nosniff",
    "Referrer-Policy": "no-referrer",
    "Cross-Origin-Resource-Policy": "same-origin",
}
_WILDCARDS = ("", "0.0.0.0", "::")


class GuardError(AnimkitError, RuntimeError):
    """The request guard could not be put in front of viser's server (an unsupported viser version)."""


def _split_host(value: str) -> tuple[str, str] | None:
    """``host[:port]`` or ``[v6][:port]`` -> (host lowercased without brackets, port text), or None if malformed."""
    v = value.strip()
    if not v or any(c in v for c in " /\\@?#"):
        return None
    if v.startswith("["):
        end = v.find("]")
        if end < 0:
            return None
        host, rest = v[1:end], v[end + 1:]
        if rest and not rest.startswith(":"):
            return None
        port = rest[1:]
    else:
        if v.count(":") > 1:
            return None  # a bare IPv6 address in Host is not valid HTTP
        host, _, port = v.partition(":")
    if port and not port.isdigit():
        return None
    return host.lower().rstrip("."), port


def _ip(host: str) -> ipaddress.IPv4Address | ipaddress.IPv6Address | None:
    try:
        return ipaddress.ip_address(host)
    except ValueError:
        return None


class RequestPolicy:
    """Which ``Host`` and ``Origin`` headers the editor's server accepts (see the module docstring).

    Parameters
    ----------
    bind_host : str
        The address the server binds (``127.0.0.1`` by default; ``0.0.0.0`` / ``::`` for every interface).
    extra_hosts : iterable of str
        More host names to answer to (e.g. a name in ``/etc/hosts`` used to reach a remote editor).

    Attributes
    ----------
    refused : list of (status, reason)
        Every refused request, oldest first (the last 100).
    """

    def __init__(self, bind_host: str = "127.0.0.1", extra_hosts: Iterable[str] = ()) -> None:
        self.bind_host = bind_host.strip().strip("[]").lower()
        bound = _ip(self.bind_host)
        self.beyond_loopback = self.bind_host in _WILDCARDS or not (
            self.bind_host == "localhost" or (bound is not None and bound.is_loopback))
        names = {"localhost", *(h.strip().lower().rstrip(".") for h in extra_hosts if h.strip())}
        if self.bind_host not in _WILDCARDS:
            names.add(self.bind_host)
        if self.beyond_loopback:
            with contextlib.suppress(OSError):
                hn = socket.gethostname().lower()
                names.update({hn, hn.split(".")[0]})
        self.names = frozenset(names)
        self.refused: list[tuple[int, str]] = []
        self._lock = threading.Lock()

    def host_ok(self, host_header: str | None) -> bool:
        """Whether a request with this ``Host`` header is for this editor."""
        if host_header is None:
            return False
        split = _split_host(host_header)
        if split is None:
            return False
        host = split[0]
        if host in self.names:
            return True
        ip = _ip(host)
        if ip is None:
            return False  # a name: only those listed (a rebinding attack brings its own name)
        return ip.is_loopback or self.beyond_loopback or str(ip) == self.bind_host

    def origin_ok(self, origin: str | None, host_header: str | None) -> bool:
        """Whether a WebSocket from a page of this ``Origin`` is the editor's own page (``http://`` + Host)."""
        if origin is None or host_header is None or not self.host_ok(host_header):
            return False
        o = origin.strip().lower()
        if not o.startswith("http://"):
            return False
        a, b = _split_host(o[len("http://"):]), _split_host(host_header)
        if a is None or b is None:
            return False
        return a[0] == b[0] and (a[1] or "80") == (b[1] or "80")

    def _refuse(self, connection: Any, status: http.HTTPStatus, why: str) -> Any:
        with self._lock:
            self.refused.append((int(status), why))
            del self.refused[:-100]
        log.warning("animkit editor: refused a request (%d): %s", int(status), why)
        resp = connection.respond(status, f"{status.phrase}: {why}\n")
        harden(resp)
        return resp

    def check(self, connection: Any, request: Any) -> Any:
        """None when the request may go on, else the refusal (a websockets ``Response``)."""
        headers = request.headers
        hosts = headers.get_all("Host")
        if len(hosts) != 1 or not self.host_ok(hosts[0]):
            shown = hosts[0] if len(hosts) == 1 else f"{len(hosts)} Host headers"
            return self._refuse(connection, http.HTTPStatus.MISDIRECTED_REQUEST,
                                f"this editor does not answer to Host {shown!r:.80} (DNS rebinding?)")
        upgrade = ",".join(headers.get_all("Upgrade")).lower()
        if "websocket" in upgrade or "Sec-WebSocket-Key" in headers:
            origins = headers.get_all("Origin")
            if len(origins) != 1 or not self.origin_ok(origins[0], hosts[0]):
                shown = origins[0] if len(origins) == 1 else f"{len(origins)} Origin headers"
                return self._refuse(connection, http.HTTPStatus.FORBIDDEN,
                                    f"WebSocket from origin {shown!r:.80}: only the editor's own page may connect")
        return None

    def wrap(self, inner: Any, extra: Any = None) -> Any:
        """A ``process_request`` that runs :meth:`check`, then ``extra`` (the editor's own pages, may answer None),
        then ``inner`` (viser's), hardening what they answer."""

        def process_request(connection: Any, request: Any) -> Any:
            refused = self.check(connection, request)
            if refused is not None:
                return refused
            out = extra(connection, request) if extra is not None else None
            if out is not None:
                return harden(out)
            out = inner(connection, request) if inner is not None else None
            if inspect.isawaitable(out):
                async def later() -> Any:
                    return harden(await out)
                return later()
            return harden(out)

        process_request.animkit_guard = self  # type: ignore[attr-defined]
        return process_request


def harden(response: Any) -> Any:
    """Add the anti-framing and no-sniff headers to a websockets ``Response`` (None passes through)."""
    if response is not None:
        for k, v in _HARDENING.items():
            if k not in response.headers:
                response.headers[k] = v
    return response


_PATCH_LOCK = threading.Lock()


@contextlib.contextmanager
def install_request_guard(policy: RequestPolicy, extra: Any = None) -> Iterator[list[Any]]:
    """While active, viser's call of ``websockets.asyncio.server.serve`` gets ``policy`` in front of its handler
    (and ``extra``, a ``process_request``-like function answering the editor's own pages, between the two).

    Yields the list of ``process_request`` functions installed (empty if viser never called ``serve``: the caller
    must then refuse to go on).  Only calls whose ``process_request`` is viser's HTTP handler are changed; the
    original ``serve`` is back when the block ends.  A lock keeps two editors from overlapping.
    """
    import websockets.asyncio.server as ws_server

    installed: list[Any] = []
    with _PATCH_LOCK:
        original = ws_server.serve

        def serve(handler: Any, *args: Any, process_request: Any = None, **kwargs: Any) -> Any:
            if getattr(process_request, "__qualname__", "").endswith("viser_http_server"):
                process_request = policy.wrap(process_request, extra)
                installed.append(process_request)
            return original(handler, *args, process_request=process_request, **kwargs)

        setattr(ws_server, "serve", serve)  # noqa: B010 - a module attribute, restored below
        try:
            yield installed
        finally:
            setattr(ws_server, "serve", original)  # noqa: B010


def confine_path(text: str | os.PathLike[str], root: str | os.PathLike[str], *, what: str = "path") -> Path:
    """The file ``text`` names inside ``root``, or :class:`InvalidInputError` when it would be outside.

    ``text`` must be relative (to ``root``), without ``..`` components, NUL bytes or a drive; the file it names,
    with every symlink resolved, must lie inside ``root`` (symlinks resolved too).  Returns ``root / text``
    (not resolved: a symlink inside the root that points inside it is written through, see
    :func:`animkit._fileio.atomic_write`).
    """
    raw = os.fspath(text)
    s = raw.strip()
    if not s:
        raise InvalidInputError(f"{what} is empty")
    if "\x00" in s:
        raise InvalidInputError(f"{what} contains a NUL byte")
    base = Path(root).resolve()
    win = PureWindowsPath(s)
    if PurePosixPath(s).is_absolute() or win.is_absolute() or win.drive or s.startswith("~"):
        raise InvalidInputError(f"{what} {s!r:.200} is absolute; give a path relative to the save folder {base}")
    if any(part == ".." for part in PurePosixPath(s.replace("\\", "/")).parts):
        raise InvalidInputError(f"{what} {s!r:.200} leaves the save folder {base} ('..' is not allowed)")
    candidate = base / s
    try:
        resolved = candidate.resolve()
    except (OSError, RuntimeError) as err:  # a symlink loop
        raise InvalidInputError(f"{what} {s!r:.200} cannot be resolved: {err}") from err
    if not resolved.is_relative_to(base):
        raise InvalidInputError(f"{what} {s!r:.200} resolves to {resolved}, outside the save folder {base} "
                                "(a symlink?)")
    return candidate
