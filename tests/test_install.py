"""The install: one version everywhere, compatible ranges, a lock that pins them, lazy extras."""

import importlib.metadata
import re
import sys
import tomllib

import pytest
from conftest import ROOT, SCENARIOS, run_cli
from packaging.markers import default_environment
from packaging.requirements import Requirement
from packaging.utils import canonicalize_name
from packaging.version import Version

import quad_ctrl
from quad_ctrl.cli import main

PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())
LOCK_FILE = ROOT / "requirements.lock"
# the mujoco / dm-control pair moves together (pyproject.toml says why): tighter than the rule
PAIRED = {"mujoco": "4.1", "dm-control": "1.0.53"}


def lock() -> dict[str, Version]:
    pins = {}
    for line in LOCK_FILE.read_text().splitlines():
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        name, _, version = line.partition("==")
        assert version, f"requirements.lock: {line!r} is not an exact pin"
        pins[canonicalize_name(name)] = Version(version)
    return pins


def declared() -> list[Requirement]:
    """Base dependencies and every extra's, without self-references; not `rl-train`'s.

    `rl-train` (the PPO example: stable-baselines3, over torch's CPU build) is pinned by
    examples/rl/requirements.txt, not by CI's lock (tests/test_ppo_example.py checks it).
    """
    reqs = [Requirement(r) for r in PYPROJECT["project"]["dependencies"]]
    for name, extra in PYPROJECT["project"]["optional-dependencies"].items():
        if name == "rl-train":
            continue
        reqs += [Requirement(r) for r in extra]
    return [r for r in reqs if canonicalize_name(r.name) != "quad-ctrl"]


def test_one_version_everywhere():
    v = quad_ctrl.__version__
    assert re.fullmatch(r"\d+\.\d+\.\d+", v)
    assert PYPROJECT["project"]["dynamic"] == ["version"]  # read from quad_ctrl/__init__.py
    assert PYPROJECT["tool"]["hatch"]["version"]["path"] == "quad_ctrl/__init__.py"
    assert importlib.metadata.version("quad_ctrl") == v, "reinstall: pip install -e ."
    cff = re.search(r"^version: (\S+)$", (ROOT / "CITATION.cff").read_text(), re.M)
    assert cff and cff.group(1) == v
    latest = re.search(r"^## \[?(\d+\.\d+\.\d+)", (ROOT / "CHANGELOG.md").read_text(), re.M)
    assert latest and latest.group(1) == v, "CHANGELOG.md's latest heading"


def test_ranges_lower_bound_is_the_locked_version_upper_the_next_breaking_release():
    pins = lock()
    for req in declared():
        name = canonicalize_name(req.name)
        specs = {s.operator: Version(s.version) for s in req.specifier}
        assert set(specs) == {">=", "<"}, f"{req}: a range >=tested,<next-breaking"
        assert name in pins, f"{name} is not in requirements.lock"
        assert specs[">="] == pins[name], f"{req}: lower bound is not the locked (tested) version"
        low = specs[">="]
        if name in PAIRED:
            upper = Version(PAIRED[name])
        elif low.major == 0 or low.major >= 2000:  # 0.x and CalVer: the next minor
            upper = Version(f"{low.major}.{low.minor + 1}")
        else:
            upper = Version(f"{low.major + 1}")
        assert specs["<"] == upper, f"{req}: upper bound should be <{upper}"


def test_cluster_and_rl_are_extras_and_test_holds_them_all():
    base = {canonicalize_name(Requirement(r).name) for r in PYPROJECT["project"]["dependencies"]}
    extras = PYPROJECT["project"]["optional-dependencies"]
    names = {k: {canonicalize_name(Requirement(r).name) for r in v} for k, v in extras.items()}
    assert {"dask", "distributed", "gymnasium"}.isdisjoint(base)
    assert names["cluster"] == {"dask", "distributed"} and names["rl"] == {"gymnasium"}
    assert names["rl-train"] == {"quad-ctrl", "stable-baselines3"}  # torch: the user's CPU build
    test_self = [Requirement(r) for r in extras["test"] if Requirement(r).name == "quad_ctrl"]
    assert len(test_self) == 1 and test_self[0].extras == set(extras) - {"test", "rl-train"}
    assert {"pytest", "hypothesis", "ruff", "build", "packaging"} <= names["test"]


def test_lock_pins_everything_the_test_install_needs():
    """Closure: every requirement of a locked package (markers of this Python) is locked too."""
    pins = lock()
    env = default_environment()
    checked = 0
    for name, version in pins.items():
        try:
            dist = importlib.metadata.distribution(name)
        except importlib.metadata.PackageNotFoundError:
            continue
        if Version(dist.version) != version:
            continue  # a user's environment with another release: its requirements may differ
        checked += 1
        for text in dist.requires or ():
            req = Requirement(text)
            if req.marker is not None and not req.marker.evaluate({**env, "extra": ""}):
                continue
            dep = canonicalize_name(req.name)
            assert dep in pins, f"{name} {version} needs {req}, not in requirements.lock"
            assert pins[dep] in req.specifier, f"{name} needs {req}; locked {pins[dep]}"
    assert checked >= 10  # the test install itself follows the lock (CI: pip install -c ...)
    assert "quad-ctrl" not in pins  # the project itself is not pinned


def test_ci_and_readme_install_with_the_lock():
    ci = (ROOT / ".ci" / "run").read_text()
    installs = [ln for ln in ci.splitlines() if re.search(r"\bpip\"? install\b", ln)]
    assert len(installs) >= 3
    assert all("-c " in ln and "requirements.lock" in ln for ln in installs), installs


def test_a_missing_cluster_extra_is_a_clear_error(monkeypatch, tmp_path, capsys):
    monkeypatch.setitem(sys.modules, "distributed", None)  # import fails as if not installed
    sweep = tmp_path / "s.toml"
    sweep.write_text(
        f'name = "s"\nbase = "{SCENARIOS / "paper.toml"}"\nseed = 0\nruns = 2\n'
        '[[parameters]]\nkey = "disturbances[0].scale"\ndist = "uniform"\nlow = 0.5\nhigh = 1.5\n'
    )
    out = tmp_path / "out"
    assert main(["sweep", str(sweep), "--scheduler", "local", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert re.search(r"pip install 'quad[-_]ctrl\[cluster\]'", err) and "--scheduler local" in err
    assert "Traceback" not in err and len(err.splitlines()) == 1
    assert not out.exists()  # refused before any folder is made


@pytest.mark.slow
def test_quad_ctrl_imports_without_the_extras():
    code = (
        "import sys\n"
        "for m in ('dask', 'distributed', 'gymnasium'): sys.modules[m] = None\n"
        "import quad_ctrl, quad_ctrl.cli, quad_ctrl.studies.sweep, quad_ctrl.env\n"
        "print(quad_ctrl.load_scenario('paper').name)\n"
    )
    r = run_cli([sys.executable, "-c", code])
    assert r.returncode == 0 and r.stdout == "paper\n", r.stderr


@pytest.mark.parametrize("name", ["requirements.lock", "CITATION.cff"])
def test_sdist_ships(name):
    include = PYPROJECT["tool"]["hatch"]["build"]["targets"]["sdist"]["include"]
    assert name in include and (ROOT / name).is_file()
