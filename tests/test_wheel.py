"""A wheel that works outside the repository (issue 27, item 8): the built wheel holds the package and its
data (the experiment files) and nothing else, and installed into a fresh venv its `raps sweep` runs the
repository's experiment commands from another directory."""

import os
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: What the build reads; tests/, docs/ and scripts/ are copied too, so that a packaging rule that picked
#: them up would show in the wheel.
SOURCES = ("pyproject.toml", "README.md", "raps", "experiments", "tests", "docs", "scripts")
JUNK = shutil.ignore_patterns("__pycache__", "*.pyc", "*.egg-info")


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    """The wheel built from a copy of the source tree (the repository's own build/ and egg-info are
    left alone), offline: no build isolation, the installed setuptools (the dev extra's)."""
    pytest.importorskip("setuptools", minversion="77")
    src = tmp_path_factory.mktemp("src")
    for name in SOURCES:
        if (ROOT / name).is_dir():
            shutil.copytree(ROOT / name, src / name, symlinks=True, ignore=JUNK)
        elif (ROOT / name).exists():
            shutil.copy2(ROOT / name, src / name)
    out = src / "wheelhouse"
    cmd = [sys.executable, "-m", "pip", "wheel", str(src), "--no-deps", "--no-build-isolation", "-q"]
    subprocess.run([*cmd, "-w", str(out)], check=True, capture_output=True, text=True, timeout=180, cwd=src)
    (built,) = out.glob("raps_rl-*.whl")
    return built


def source_files() -> set[str]:
    return {
        p.relative_to(ROOT).as_posix()
        for p in (ROOT / "raps").rglob("*.py")
        if "__pycache__" not in p.parts and "experiments" not in p.relative_to(ROOT / "raps").parts
    }


@pytest.mark.wheel
def test_wheel_holds_the_package_and_its_experiment_files_only(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    assert source_files() <= names, sorted(source_files() - names)
    experiments = {f"raps/experiments/{p.name}" for p in (ROOT / "experiments").glob("*.yaml")}
    assert experiments and experiments <= names, sorted(experiments - names)
    top = {n.split("/")[0] for n in names}
    assert top == {"raps", wheel.name.split("-")[0] + "-" + wheel.name.split("-")[1] + ".dist-info"}, top
    assert not [n for n in names if "__pycache__" in n or n.endswith(".pyc")]
    entry_points = zipfile.ZipFile(wheel).read(next(n for n in names if n.endswith("entry_points.txt")))
    assert b"raps = raps.cli:main" in entry_points


@pytest.mark.wheel
def test_wheel_runs_sweeps_outside_the_repository(wheel, tmp_path):
    """A fresh venv gets the wheel (no dependencies: those of this interpreter are put on its path by a
    .pth file, so nothing is downloaded) and runs the repository's sweep commands from an empty
    directory."""
    pytest.importorskip("yaml", reason="raps sweep needs the sweep extra")
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True, timeout=120)
    python = venv / "bin" / "python"
    site = subprocess.run(
        [python, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout.strip()
    Path(site, "deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    pip = [sys.executable, "-m", "pip", "--python", str(python), "install", "-q", "--no-deps", "--no-index"]
    subprocess.run([*pip, str(wheel)], check=True, capture_output=True, text=True, timeout=180)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env.setdefault("MUJOCO_GL", "egl")

    def run(*args: str) -> str:
        out = subprocess.run(args, capture_output=True, text=True, cwd=elsewhere, env=env, timeout=300)
        assert out.returncode == 0, out.stderr[-3000:]
        return out.stdout

    where = run(str(python), "-c", "import raps; print(raps.__file__)")
    assert Path(where.strip()).is_relative_to(venv), where
    raps = str(venv / "bin" / "raps")
    for name in ("experiments/metaworld-six.yaml", "metaworld-six"):
        text = run(raps, "sweep", name, "--dry-run")
        assert text.startswith("experiment metaworld-six, scale cpu: 36 trials"), text[:300]
    assert not list(elsewhere.iterdir())  # a dry run writes nothing


def test_sweep_finds_the_shipped_experiment_files_by_name(tmp_path, monkeypatch):
    from raps.sweep.experiment import packaged_experiments, read_experiment_file

    shipped = sorted(p.stem for p in (ROOT / "experiments").glob("*.yaml"))
    assert packaged_experiments() == shipped
    text = (ROOT / "experiments" / "metaworld-six.yaml").read_text()
    monkeypatch.chdir(tmp_path)  # no experiments/ here
    for name in ("metaworld-six", "metaworld-six.yaml", "experiments/metaworld-six.yaml"):
        where, found = read_experiment_file(name)
        assert found == text and "shipped with raps" in where
    Path("experiments").mkdir()
    Path("experiments/metaworld-six.yaml").write_text("name: mine\n")  # a local file comes first
    assert read_experiment_file("experiments/metaworld-six.yaml") == (
        "experiments/metaworld-six.yaml",
        "name: mine\n",
    )
    for missing in ("no-such-experiment", "other/metaworld-six.yaml"):
        with pytest.raises(
            ValueError, match="does not exist; the experiment files that ship with raps.*metaworld-six"
        ):
            read_experiment_file(missing)
