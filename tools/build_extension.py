"""``make build``: vendor ``core`` into the add-on, fetch the wheels, build one zip per platform.

Reads ``blender_manifest.toml`` (the only source of extension metadata) for the wheel files,
downloads any that are missing into ``.cache/wheels`` with pip, stages the package in
``build/quadmesh`` (the add-on's modules, ``core`` as a subpackage, the manifest, the wheels),
then runs the extension builder that ships inside the ``bpy`` wheel with ``--split-platforms``.
``--validate`` only validates the staged package.
"""

from __future__ import annotations

import argparse
import importlib.util
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
CACHE = ROOT / ".cache" / "wheels"
STAGE = ROOT / "build" / "quadmesh"
DIST = ROOT / "dist"


def blender_ext() -> tuple[Path, Path]:
    """Paths of the extension builder and the valid-tags file inside the installed bpy wheel."""
    spec = importlib.util.find_spec("bpy")
    if spec is None or not spec.submodule_search_locations:
        sys.exit("the bpy wheel is not installed: run `make venv`")
    base = Path(next(iter(spec.submodule_search_locations)))
    version = next(p for p in base.iterdir() if p.is_dir() and p.name[0].isdigit())
    cli = version / "scripts/addons_core/bl_pkg/cli/blender_ext.py"
    tags = version / "scripts/modules/_bpy_internal/extensions/tags.py"
    return cli, tags


def fetch_wheels(names: list[str]) -> None:
    CACHE.mkdir(parents=True, exist_ok=True)
    for name in names:
        if (CACHE / name).exists():
            continue
        dist, version, py, _abi, plat = name[: -len(".whl")].split("-")
        subprocess.run(
            [
                sys.executable,
                "-m",
                "pip",
                "download",
                "--quiet",
                "--no-deps",
                "--only-binary=:all:",
                "--platform",
                plat.split(".")[-1],
                "--python-version",
                f"{py[2]}.{py[3:]}",
                "-d",
                str(CACHE),
                f"{dist}=={version}",
            ],
            check=True,
        )
        if not (CACHE / name).exists():
            sys.exit(f"pip did not produce {name}")


def stage() -> Path:
    manifest = tomllib.loads((ROOT / "blender_manifest.toml").read_text())
    wheels = [Path(w).name for w in manifest.get("wheels", [])]
    fetch_wheels(wheels)
    if STAGE.exists():
        shutil.rmtree(STAGE)
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc")
    shutil.copytree(ROOT / "blender_quadmesh", STAGE, ignore=ignore)
    shutil.copytree(ROOT / "core", STAGE / "core", ignore=ignore)
    shutil.copy(ROOT / "blender_manifest.toml", STAGE / "blender_manifest.toml")
    (STAGE / "wheels").mkdir()
    for w in wheels:
        shutil.copy(CACHE / w, STAGE / "wheels" / w)
    return STAGE


def install_built(bpy) -> bool:
    """Install and enable the newest built linux-x64 zip in ``bpy``'s user folder.

    For the headless tools (demo, Blender bench); False, with a message, when there is none.
    """
    zips = sorted(DIST.glob("quadmesh-*-linux_x64.zip"))
    if not zips:
        print("error: no extension zip; run `make build`", file=sys.stderr)
        return False
    bpy.ops.extensions.package_install_files(
        filepath=str(zips[-1]), repo="user_default", enable_on_install=True
    )
    return True


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--validate", action="store_true", help="validate the staged package only")
    args = ap.parse_args(argv)
    cli, tags = blender_ext()
    src = stage()
    if args.validate:
        cmd = [sys.executable, str(cli), "validate", "--valid-tags", str(tags), str(src)]
    else:
        DIST.mkdir(exist_ok=True)
        for old in DIST.glob("quadmesh-*.zip"):
            old.unlink()
        cmd = [
            sys.executable,
            str(cli),
            "build",
            "--source-dir",
            str(src),
            "--output-dir",
            str(DIST),
            "--valid-tags",
            str(tags),
            "--split-platforms",
        ]
    return subprocess.run(cmd).returncode


if __name__ == "__main__":
    sys.exit(main())
