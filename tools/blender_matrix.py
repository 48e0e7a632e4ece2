"""The Blender tests on every Blender version the extension claims (``make test``).

Each version in ``tests/blender/versions/`` (one requirements file per version: its exact pins,
and on its first line the Python it needs) gets its own venv in ``.venvs/bpy-<version>``, made
with that Python (3.11 from the machine, 3.13 through pyenv) and reinstalled when its pins
change; a file whose first line is ``# venv: .venv`` names the development venv instead (its
bpy pinned in requirements.txt). The venvs are set up two at a time (the downloads dominate)
while the tests run one version at a time. The zip is built once, by the development venv, and every version installs that same
file (``QUADMESH_ZIP``) and runs ``tests/blender`` in its own process. A version whose venv
cannot be set up fails the run, as a failing test does: nothing is skipped.

    python tools/blender_matrix.py [--only 4.2 5.3] [-- pytest options]
"""

from __future__ import annotations

import argparse
import hashlib
import os
import re
import shutil
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
VERSIONS = ROOT / "tests" / "blender" / "versions"
VENVS = ROOT / ".venvs"

#: Seconds one version's tests may take (about 15 here): a Blender that hangs, at exit say,
#: fails the run instead of stalling it.
TIMEOUT = 300


def versions() -> list[tuple[str, Path]]:
    """``(version, requirements file)``, oldest first."""
    files = sorted(VERSIONS.glob("*.txt"), key=lambda p: tuple(map(int, p.stem.split("."))))
    return [(p.stem, p) for p in files]


def python_for(requirements: Path) -> tuple[list[str], dict]:
    """The command and environment that run the Python the first line names (``# python:
    3.13``): ``python3.11`` from the machine, others through pyenv as on these machines."""
    first = requirements.read_text().splitlines()[0]
    match = re.fullmatch(r"#\s*python:\s*(\d+\.\d+)(?:\s+pyenv\s+(\S+))?\s*", first)
    if not match:
        raise SystemExit(f"{requirements}: the first line must be '# python: X.Y [pyenv X.Y.Z]'")
    minor, pyenv = match.groups()
    env = dict(os.environ)
    if pyenv:
        env["PYENV_VERSION"] = pyenv
    return [f"python{minor}"], env


def ensure_venv(version: str, requirements: Path) -> Path:
    """The venv's Python, with exactly the pinned packages; raises ``RuntimeError`` with pip's
    or venv's output where it cannot be set up."""
    named = re.fullmatch(r"#\s*venv:\s*(\S+)\s*", requirements.read_text().splitlines()[0])
    if named:
        python = ROOT / named.group(1) / "bin" / "python"
        if not python.exists():
            raise RuntimeError(f"{python} does not exist: run `make venv`")
        return python
    venv = VENVS / f"bpy-{version}"
    python = venv / "bin" / "python"
    stamp = venv / f".installed-{hashlib.sha256(requirements.read_bytes()).hexdigest()[:16]}"
    if stamp.exists() and python.exists():
        return python
    shutil.rmtree(venv, ignore_errors=True)
    command, env = python_for(requirements)
    steps = [
        [*command, "-m", "venv", str(venv)],
        [str(python), "-m", "pip", "install", "--quiet", "--disable-pip-version-check",
         "-r", str(requirements)],
    ]  # fmt: skip
    for step in steps:
        done = subprocess.run(step, env=env, capture_output=True, text=True)
        if done.returncode != 0:
            raise RuntimeError(f"{' '.join(step)} failed:\n{done.stdout}{done.stderr}")
    stamp.touch()
    return python


def build_zip() -> Path:
    subprocess.run(
        [sys.executable, str(ROOT / "tools" / "build_extension.py")],
        check=True,
        cwd=ROOT,
        stdout=subprocess.DEVNULL,
    )
    zips = sorted((ROOT / "dist").glob("quadmesh-*-linux_x64.zip"))
    if not zips:
        raise SystemExit("the build produced no linux-x64 zip")
    return zips[-1]


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    pytest_args = argv[argv.index("--") + 1 :] if "--" in argv else []
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", nargs="*", help="these versions only (e.g. 4.2 5.3)")
    args = parser.parse_args(argv[: argv.index("--")] if "--" in argv else argv)
    chosen = [(v, r) for v, r in versions() if not args.only or v in args.only]
    if not chosen:
        raise SystemExit(f"no such version in {VERSIONS}: {args.only}")
    zip_path = build_zip()
    pool = ThreadPoolExecutor(max_workers=2)
    setups = [pool.submit(ensure_venv, version, requirements) for version, requirements in chosen]
    rows = []
    for (version, requirements), setup in zip(chosen, setups):
        try:
            python = setup.result()
        except RuntimeError as exc:
            print(f"Blender {version}: cannot set up its venv\n{exc}", file=sys.stderr)
            rows.append((version, "venv failed", 0.0))
            continue
        start = time.perf_counter()
        print(f"== Blender {version} ({requirements.name}) ==", flush=True)
        env = dict(os.environ, QUADMESH_ZIP=str(zip_path))
        command = [str(python), "-m", "pytest", "tests/blender", "-q", *pytest_args]
        try:
            done = subprocess.run(command, cwd=ROOT, env=env, timeout=TIMEOUT)
            code = done.returncode
            status = "passed" if code == 0 else f"failed (pytest exit {code})"
        except subprocess.TimeoutExpired:
            status = f"did not finish in {TIMEOUT} s"
        rows.append((version, status, time.perf_counter() - start))
    print("\nBlender version matrix:")
    for version, status, seconds in rows:
        print(f"  {version:>5}  {status:<28} {seconds:6.1f} s")
    return 0 if all(status == "passed" for _, status, _ in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
