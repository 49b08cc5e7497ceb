"""uavrelay as an installed package: a wheel carries the JSBSim models and finds them through
importlib.resources, ``uavrelay --version`` and ``uavrelay.__version__`` agree with the package
metadata, and the README's Python API example runs as written.

CI installs the project non-editable (``pip install ".[test]"``) and runs the tests with
``PYTHONSAFEPATH=1`` (the working directory is not put on ``sys.path``), so every import here is
of the installed package; a source tree or an editable install finds the models beside the
package instead (flight_sim.jsbsim_boundary.MODELS_ROOT).
"""

from __future__ import annotations

import importlib.metadata
import re
import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path

import pytest

import flight_sim
import uavrelay
from flight_sim.jsbsim_boundary import MODELS_ROOT

REPO = Path(__file__).resolve().parents[1]


def model_dirs() -> list[Path]:
    """Every directory under aircraft/ that holds model XML (airframes, their Engines, systems)."""
    return sorted({p.parent.relative_to(REPO / "aircraft") for p in (REPO / "aircraft").rglob("*.xml")})


def test_every_model_directory_is_packaged():
    config = tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["setuptools"]
    for d in model_dirs():
        name = ".".join(("flight_sim", "aircraft", *d.parts))
        assert name in config["packages"], f"pyproject.toml [tool.setuptools] packages lacks {name}"
        assert name in config["package-data"], f"pyproject.toml [tool.setuptools.package-data] lacks {name}"
    assert config["package-dir"]["flight_sim.aircraft"] == "aircraft"


def test_the_imported_package_finds_its_models():
    assert (MODELS_ROOT / "aircraft" / "paper_uav" / "paper_uav.xml").is_file()
    installed = REPO not in Path(flight_sim.__file__).resolve().parents
    if installed:  # a wheel: the models are the package's own data, not the repository's
        assert MODELS_ROOT == Path(flight_sim.__file__).resolve().parent


def test_version_is_the_package_metadata():
    version = importlib.metadata.version("uavrelay")
    assert uavrelay.__version__ == version
    proc = subprocess.run([sys.executable, "-m", "uavrelay", "--version"], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0 and proc.stdout.strip() == f"uavrelay {version}"


@pytest.mark.slow
def test_the_wheel_carries_every_model_file(tmp_path: Path):
    proc = subprocess.run([sys.executable, "-m", "pip", "wheel", str(REPO), "--no-deps", "-q", "-w", str(tmp_path)],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    (wheel,) = tmp_path.glob("uavrelay-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    for xml in (REPO / "aircraft").rglob("*.xml"):
        assert f"flight_sim/aircraft/{xml.relative_to(REPO / 'aircraft').as_posix()}" in names, xml
    for package in ("planner", "flight_sim", "mavlink_bridge", "uavrelay"):
        assert f"{package}/__init__.py" in names
    entry_points = next(n for n in names if n.endswith("entry_points.txt"))
    assert "uavrelay = uavrelay.cli:main" in zipfile.ZipFile(wheel).read(entry_points).decode()


@pytest.mark.slow
def test_the_readme_python_example_runs(tmp_path: Path, monkeypatch: pytest.MonkeyPatch):
    readme = (REPO / "README.md").read_text(encoding="utf-8")
    section = readme.split("## Python API", 1)[1]
    (code,) = re.findall(r"```python\n(.*?)```", section.split("\n## ", 1)[0], flags=re.S)
    monkeypatch.chdir(tmp_path)  # the example writes runs/ where it runs
    namespace: dict = {}
    exec(compile(code, "README.md (Python API)", "exec"), namespace)
    flight = namespace["flight"]
    assert flight.ok and flight.measured_energy_J["thrust_power"] > 0
    assert (tmp_path / "runs" / "api" / "plans" / "circular.json").is_file()
