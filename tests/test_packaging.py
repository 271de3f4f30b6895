"""One `mjdrive` namespace: no clash with python-control, no shadowing by the working directory,
and a wheel that carries the scenarios, roads and data it needs."""

from __future__ import annotations

import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGE_FOLDERS = ("models", "world", "vehicle", "estimation", "control", "scenarios", "data")


def _python(code: str, cwd: Path, env: dict[str, str] | None = None) -> str:
    done = subprocess.run(
        [sys.executable, "-c", code], cwd=cwd, env=env, capture_output=True, text=True, check=False
    )
    assert done.returncode == 0, done.stderr
    return done.stdout.strip()


def test_python_control_and_mjdrive_in_one_process() -> None:
    control = pytest.importorskip("control")  # python-control, a test dependency
    from mjdrive.control import rhsc

    assert hasattr(control, "tf") and hasattr(control, "lqr")  # python-control's own API
    assert Path(control.__file__).resolve().parent != ROOT / "control"
    assert Path(rhsc.__file__).resolve().parent == ROOT / "control"


def test_a_models_folder_in_the_working_directory_does_not_shadow(tmp_path: Path) -> None:
    for name in ("models", "control", "scenarios"):
        (tmp_path / name).mkdir()
        (tmp_path / name / "__init__.py").write_text("raise ImportError('the user folder')\n")
        (tmp_path / name / "params.py").write_text("raise ImportError('the user folder')\n")
    out = _python(
        "import mjdrive.models.params as p, mjdrive.scenarios.config as c; "
        "print(p.__file__); print(c.resolve_scenario('lk-bank')['name'])",
        tmp_path,
    )
    params_file, name = out.splitlines()
    assert Path(params_file).resolve() == ROOT / "models" / "params.py"
    assert name == "lk-bank"


def _source_copy(target: Path) -> Path:
    """The project's files (git's tracked and untracked-but-not-ignored ones, as a fresh clone
    would hold them plus the work in progress) copied to `target`, so that building a wheel
    leaves no `build/` in the checkout and takes no stale file from one."""
    listed = subprocess.run(
        ["git", "ls-files", "--cached", "--others", "--exclude-standard", "-z"],
        cwd=ROOT, capture_output=True, text=True, check=True,
    ).stdout.split("\0")  # fmt: skip
    for name in filter(None, listed):
        source = ROOT / name
        if source.is_file():
            (target / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(source, target / name)
    return target


@pytest.fixture(scope="module")
def wheel(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("wheel")
    source = _source_copy(tmp_path_factory.mktemp("source"))
    done = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q",
         "-w", str(folder), str(source)],
        capture_output=True, text=True, check=False,
    )  # fmt: skip
    if done.returncode != 0:
        pytest.fail(f"building the wheel failed:\n{done.stderr[-3000:]}")
    return next(folder.glob("mjdrive-*.whl"))


@pytest.mark.slow
def test_wheel_holds_the_packages_scenarios_roads_and_data(wheel: Path) -> None:
    names = set(zipfile.ZipFile(wheel).namelist())
    for expected in (
        "mjdrive/__init__.py",
        "mjdrive/control/rhsc.py",
        "mjdrive/scenarios/builtin/banked-curve.toml",
        "mjdrive/scenarios/studies/reproduce.py",
        "mjdrive/models/sedan/params.toml",
        "mjdrive/models/sedan/sedan.xml",
        "mjdrive/data/engine/si_3p0l_v6_bsfc_gpkwh.csv",
        "mjdrive/data/traffic/fhwa_acc_platoon_10hz.csv",
        "mjdrive/data/roads/crest-curve.xodr",
        "mjdrive/world/roads/public-road.toml",
    ):
        assert expected in names, expected
    assert not any(n.startswith(("models/", "control/", "tests/")) for n in names)
    tracked = subprocess.run(
        ["git", "ls-files", *PACKAGE_FOLDERS], cwd=ROOT, capture_output=True, text=True, check=True
    ).stdout.split()
    missing = [f for f in tracked if f"mjdrive/{f}" not in names]
    assert not missing, f"files the wheel leaves out: {missing}"


@pytest.mark.slow
def test_installed_wheel_runs_from_any_directory(wheel: Path, tmp_path: Path) -> None:
    target = tmp_path / "site"
    subprocess.run(
        [sys.executable, "-m", "pip", "install", "--no-deps", "-q", "--target", str(target),
         str(wheel)],
        check=True, capture_output=True,
    )  # fmt: skip
    (tmp_path / "models").mkdir()
    (tmp_path / "models" / "__init__.py").write_text("raise ImportError('the user folder')\n")
    code = (
        "import mjdrive, mjdrive.models.engine_map as e, mjdrive.scenarios.config as c\n"
        "from mjdrive.models.params import load_vehicle\n"
        "from mjdrive.world.road_file import load_road\n"
        "print(mjdrive.__file__)\n"
        "print(c.resolve_scenario('acc-traffic')['name'])\n"
        "print(load_road('public-road').length_m > 1000)\n"
        "print(e.load_engine_map(load_vehicle('sedan').powertrain) is not None)\n"
    )
    env = {"PYTHONPATH": str(target), "PATH": "/usr/bin:/bin"}
    out = _python(code, tmp_path, env).splitlines()
    assert out[0].startswith(str(target)), out
    assert out[1:] == ["acc-traffic", "True", "True"]
