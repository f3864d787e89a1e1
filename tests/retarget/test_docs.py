"""The Python examples in docs/retarget.md run as written (from the repository root)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
DOC = ROOT / "docs" / "retarget.md"


def test_doc_examples_run(tmp_path, monkeypatch):
    if not DOC.exists():
        pytest.skip("docs/retarget.md not beside the tests")
    blocks = re.findall(r"```python\n(.*?)```", DOC.read_text(encoding="utf-8"), flags=re.S)
    assert len(blocks) >= 2
    monkeypatch.chdir(tmp_path)
    (tmp_path / "tests").symlink_to(ROOT / "tests")
    namespace: dict[str, object] = {}
    for block in blocks:
        exec(compile(block, str(DOC), "exec"), namespace)
    assert (tmp_path / "cesium_walk.glb").stat().st_size > 400_000
    assert namespace["res"].motion.n_frames == 344
