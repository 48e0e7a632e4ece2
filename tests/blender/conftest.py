"""Headless Blender tests with the ``bpy`` wheel: build the extension, install it, use it.

Run in their own pytest process (``make test`` does), because two things must happen before
anything imports ``bpy`` or ``shapely``: ``BLENDER_USER_RESOURCES`` points at a temporary folder
(so nothing is written to the home directory), and the venv's own shapely is hidden, so the
operator can only run on the shapely wheel bundled in the extension zip.
"""

from __future__ import annotations

import importlib.abc
import importlib.machinery
import os
import sys
import sysconfig
import tempfile
from pathlib import Path

import pytest

from tools.blender_matrix import build_zip

ROOT = Path(__file__).resolve().parents[2]
USER = Path(tempfile.mkdtemp(prefix="quadmesh-blender-"))
os.environ["BLENDER_USER_RESOURCES"] = str(USER)
VENV_SITE = sysconfig.get_paths()["purelib"]


class _HideVenvShapely(importlib.abc.MetaPathFinder):
    """Find ``shapely`` anywhere on sys.path except the venv's site-packages."""

    def find_spec(self, name, path=None, target=None):
        if name != "shapely":
            return None
        paths = [p for p in sys.path if os.path.realpath(p) != os.path.realpath(VENV_SITE)]
        return importlib.machinery.PathFinder.find_spec(name, paths)


if "shapely" in sys.modules:
    raise RuntimeError("run the Blender tests in their own process (shapely already imported)")
sys.meta_path.insert(0, _HideVenvShapely())

bpy = pytest.importorskip("bpy", reason="the bpy wheel (Blender as a module) is not installed")

MODULE = "bl_ext.user_default.quadmesh"


def pytest_report_header(config):
    return f"Blender {bpy.app.version_string} (bpy wheel), Python {sys.version.split()[0]}"


def _build_zip() -> Path:
    """The zip to install: ``QUADMESH_ZIP`` (the version matrix builds it once for every
    version), else a fresh build."""
    if os.environ.get("QUADMESH_ZIP"):
        return Path(os.environ["QUADMESH_ZIP"])
    return build_zip()


@pytest.fixture(scope="session")
def extension():
    """The built linux-x64 zip, installed into the temporary user folder and enabled."""
    zip_path = _build_zip()
    result = bpy.ops.extensions.package_install_files(
        filepath=str(zip_path), repo="user_default", enable_on_install=True
    )
    assert result == {"FINISHED"}
    assert MODULE in bpy.context.preferences.addons, "the extension did not enable"
    return zip_path


@pytest.fixture
def scene(extension):
    """An empty scene with the extension enabled."""
    bpy.ops.wm.read_homefile(use_empty=True)
    return bpy.context.scene
