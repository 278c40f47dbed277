"""Shared helpers of the Python suite. A test that needs an outside tool (the `dynaplan`
binary, Ray, Pillow) skips with the reason on a developer's machine and fails under CI=true."""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]


def need(what: str, reason: str) -> None:
    """Skip (developer machine) or fail (CI) for a missing tool."""
    if os.environ.get("CI") == "true":
        pytest.fail(f"{what} is required under CI=true: {reason}")
    pytest.skip(f"{what} missing: {reason}")


def cli_binary() -> str:
    """The `dynaplan` binary: $DYNAPLAN_BIN, else the dev build of the cargo target folder."""
    cands = [os.environ.get("DYNAPLAN_BIN")]
    target = os.environ.get("CARGO_TARGET_DIR")
    if target:
        cands.append(str(Path(target) / "debug" / "dynaplan"))
    cands.append(str(REPO / "target" / "debug" / "dynaplan"))
    for c in cands:
        if c and Path(c).is_file() and os.access(c, os.X_OK):
            return c
    found = shutil.which("dynaplan")
    if found:
        return found
    need("the dynaplan binary", "build it with `cargo build` or set DYNAPLAN_BIN")
    raise AssertionError("unreachable")


@pytest.fixture
def cli():
    """Run the CLI; returns its stdout (fails on a non-zero exit, with stderr)."""
    binary = cli_binary()

    def run(*args: str) -> str:
        p = subprocess.run([binary, *map(str, args)], capture_output=True, text=True, cwd=REPO)
        assert p.returncode == 0, f"dynaplan {' '.join(map(str, args))} failed:\n{p.stderr}"
        return p.stdout

    return run
