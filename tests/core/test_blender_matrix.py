"""The Blender version matrix (``tools/blender_matrix.py``) covers what the manifest claims."""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

from tools.blender_matrix import python_for, versions

ROOT = Path(__file__).resolve().parents[2]


def test_the_oldest_version_tested_is_the_manifests_minimum():
    manifest = tomllib.loads((ROOT / "blender_manifest.toml").read_text())
    oldest = ".".join(manifest["blender_version_min"].split(".")[:2])
    assert versions()[0][0] == oldest


def test_every_version_pins_its_bpy_numpy_and_pytest_and_its_python():
    """Each file pins bpy of its own version exactly, numpy and pytest, and names a Python
    Blender's own matches (3.11 up to 5.0, 3.13 from 5.1); the 5.0 entry is the dev venv."""
    names = [v for v, _ in versions()]
    assert {"4.2", "4.5", "5.0", "5.2", "5.3"} <= set(names)
    for version, path in versions():
        text = path.read_text()
        if text.startswith("# venv: .venv"):
            pins = (ROOT / "requirements.txt").read_text()
            assert re.search(rf"^bpy=={re.escape(version)}\.\d+$", pins, re.M)
            continue
        assert re.search(rf"^bpy=={re.escape(version)}\.\d+$", text, re.M), path
        assert re.search(r"^numpy==\d", text, re.M) and re.search(r"^pytest==\d", text, re.M)
        command, env = python_for(path)
        major, minor = map(int, version.split("."))
        assert command == (["python3.13"] if (major, minor) >= (5, 1) else ["python3.11"])
        if (major, minor) >= (5, 1):
            assert env["PYENV_VERSION"].startswith("3.13")
