"""``animkit edit``: loopback by default, free port, URL printed, explicit other hosts warn, Ctrl-C stops it."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
import urllib.request

import pytest
from click.testing import CliRunner

from animkit.cli.edit_cmd import _check_host
from animkit.cli.main import cli
from animkit.errors import InvalidInputError


def test_host_policy(capsys: pytest.CaptureFixture[str]) -> None:
    assert _check_host(None) == "127.0.0.1"
    assert _check_host("localhost") == "localhost"
    assert _check_host("0.0.0.0") == "0.0.0.0"
    assert "warning" in capsys.readouterr().err
    with pytest.raises(InvalidInputError, match="host"):
        _check_host(" ")


def test_help_lists_options() -> None:
    res = CliRunner().invoke(cli, ["edit", "--help"])
    assert res.exit_code == 0
    assert "--port" in res.output and "--host" in res.output and "--antialias" in res.output
    bad = CliRunner().invoke(cli, ["edit", "--antialias", "fast"])
    assert bad.exit_code != 0 and "fast" in bad.output


def test_edit_serves_on_loopback_and_stops_on_ctrl_c(tmp_path: object) -> None:
    pytest.importorskip("viser")
    code = "import sys; from animkit.cli.main import main; sys.exit(main())"
    proc = subprocess.Popen([sys.executable, "-c", code, "edit", "--no-env-map", "--antialias", "off"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, cwd=str(tmp_path))
    try:
        url = None
        end = time.monotonic() + 60
        assert proc.stdout is not None
        while time.monotonic() < end:
            line = proc.stdout.readline()
            if not line:
                break
            if line.startswith("animkit editor: "):
                url = line.split()[2]
                break
        assert url is not None and url.startswith("http://127.0.0.1:"), url
        with urllib.request.urlopen(url, timeout=10) as r:
            assert r.status == 200
        with urllib.request.urlopen(url.rstrip("/") + "/animkit/editor.js", timeout=10) as r:
            assert r.read().startswith(b'window.animkitConfig = {"antialias":"off"};')
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=10)
    assert proc.returncode in (0, 130)
