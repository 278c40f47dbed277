"""The installed package carries the engine's assets and works from any folder. Under CI=true
the suite must run against the package `pip install ./python` installed (the wheel's files in
site-packages), not the checkout's source folder."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import dynaplan
from conftest import REPO

PKG = Path(dynaplan.__file__).resolve().parent
SOURCE = REPO / "python" / "py" / "dynaplan"


def test_the_package_points_the_engine_at_its_own_assets():
    bundled = PKG / "assets"
    assert (bundled / "robots" / "humanoid.urdf").is_file(), f"no assets in {PKG}"
    # Every file of the workspace's assets/ is in the package, with the same bytes.
    src = REPO / "assets"
    names = sorted(str(p.relative_to(src)) for p in src.rglob("*") if p.is_file())
    missing = [n for n in names if not (bundled / n).is_file()]
    assert not missing, missing
    differ = [n for n in names if (bundled / n).read_bytes() != (src / n).read_bytes()]
    assert not differ, differ
    if os.environ.get("CI") == "true":
        assert PKG != SOURCE.resolve(), f"CI=true: the suite imported the checkout's {SOURCE}, not the installed package"
        assert not (PKG / "assets").is_symlink(), "the installed package holds a link, not the assets"


def test_an_env_runs_from_another_folder_without_dynaplan_assets(tmp_path):
    env = {k: v for k, v in os.environ.items() if k != "DYNAPLAN_ASSETS"}
    code = (
        "import os, dynaplan\n"
        "e = dynaplan.Env(seed=0, combos=[0], symbolic=True, images=False)\n"
        "obs, _ = e.reset(seed=0)\n"
        "obs, r, term, trunc, info = e.step('WAIT()')\n"
        "print(os.environ['DYNAPLAN_ASSETS'], info['status'])\n"
    )
    p = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=env, capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    assets, status = p.stdout.split()
    assert Path(assets) == PKG / "assets" and status == "Success", p.stdout


def test_dynaplan_assets_wins_over_the_bundled_copy(tmp_path):
    env = dict(os.environ, DYNAPLAN_ASSETS=str(tmp_path / "nowhere"))
    code = "import dynaplan\ndynaplan.Env(seed=0, combos=[0], symbolic=True, images=False)\n"
    p = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=env, capture_output=True, text=True)
    assert p.returncode != 0 and "nowhere" in p.stderr, p.stderr
