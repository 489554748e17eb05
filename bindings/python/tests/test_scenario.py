"""Scenarios: loading with the CLI's --set semantics, errors, TOML round trips."""

import pickle
import re

import pytest

import pixytrack
from conftest import REPO, set_args


def test_version_is_the_crate_version():
    text = (REPO / "Cargo.toml").read_text()
    ws = text[text.index("[workspace.package]") :]
    version = re.search(r'^version\s*=\s*"([^"]+)"', ws, re.M).group(1)
    assert pixytrack.__version__ == version


def test_load_applies_overrides_like_the_cli():
    sc = pixytrack.Scenario.load(
        "paper-fig5", set={"sensors.camera.model": "ideal", "duration": 5}
    )
    assert sc.duration == 5.0
    assert sc.name == "paper-fig5"
    assert re.search(r'^\[sensors\.camera\]\s*\nmodel = "ideal"', sc.to_toml(), re.M)
    # A str is read as the CLI reads what follows `=`; a list of "key=value" is --set itself.
    a = pixytrack.Scenario.load("paper-fig5", set={"controller.gains": "[0.05, 0.2, 1]"})
    b = pixytrack.Scenario.load("paper-fig5", set=["controller.gains=[0.05, 0.2, 1]"])
    c = pixytrack.Scenario.load("paper-fig5", set={"controller.gains": [0.05, 0.2, 1.0]})
    assert a == b == c
    assert a != pixytrack.Scenario.load("paper-fig5")
    # Indexing into arrays, as --set does.
    d = pixytrack.Scenario.load("paper-fig5", set={"controller.gains[0]": 0.05})
    assert "gains = [0.05, 0.5, 1.0]" in d.to_toml()


def test_load_a_file_and_a_path(tmp_path):
    f = tmp_path / "mine.toml"
    f.write_text('duration = 3.0\n[sensors]\nmodel = "geometric"\n')
    for arg in (f, str(f)):
        sc = pixytrack.Scenario.load(arg)
        assert sc.name == "mine" and sc.duration == 3.0 and sc.sensors_model == "geometric"


@pytest.mark.parametrize(
    "overrides",
    [
        {"robot.bogus": 1},
        {"duration": "abc"},
        {"duration": -1},
        {"controller.rate": 0},
        {"sensors.model": "sonar"},
    ],
)
def test_bad_overrides_raise_value_error_with_the_cli_message(cli, overrides):
    with pytest.raises(ValueError) as e:
        pixytrack.Scenario.load("paper-fig5", set=overrides)
    p = cli("check", "paper-fig5", *set_args(overrides), check=False)
    assert p.returncode != 0
    assert p.stderr.strip() == f"error: {e.value}"
    key = next(iter(overrides)).split(".")[-1]
    assert key in str(e.value) and "built-in paper-fig5" in str(e.value)


def test_bad_names_and_files_raise_value_error(tmp_path):
    # As on the command line: a name that is no built-in scenario is a file name.
    with pytest.raises(ValueError, match="nope: cannot read the scenario file"):
        pixytrack.Scenario.load("nope")
    with pytest.raises(ValueError, match="cannot read the scenario file"):
        pixytrack.Scenario.load(tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("duration = \n")
    with pytest.raises(ValueError, match="not a valid TOML file"):
        pixytrack.Scenario.load(bad)
    with pytest.raises(ValueError, match=r"--set duration: expected key.path=value"):
        pixytrack.Scenario.load("paper-fig5", set=["duration"])


def test_wrong_argument_types_raise_type_error():
    with pytest.raises(TypeError):
        pixytrack.Scenario.load(42)
    with pytest.raises(TypeError):
        pixytrack.Scenario.load("paper-fig5", set={1: 2})
    with pytest.raises(TypeError):
        pixytrack.Scenario.load("paper-fig5", set="duration=3")
    with pytest.raises(TypeError):
        pixytrack.Scenario.load("paper-fig5", set={"duration": object()})
    with pytest.raises(TypeError):
        pixytrack.Simulation("paper-fig5")


@pytest.mark.parametrize("name", pixytrack.Scenario.builtin_names())
def test_to_toml_round_trips(name):
    sc = pixytrack.Scenario.load(name)
    again = pixytrack.Scenario.from_toml(sc.to_toml())
    assert again == sc
    assert again.to_toml() == sc.to_toml()
    assert pickle.loads(pickle.dumps(sc)) == sc


def test_with_set_adds_overrides():
    sc = pixytrack.Scenario.load("paper-fig5")
    assert sc.with_set({"duration": 2}) == pixytrack.Scenario.load("paper-fig5", set={"duration": 2})
    with pytest.raises(ValueError, match="duration"):
        sc.with_set({"duration": "x"})
