"""An observation (pixytrack.Observation) reads as the documented dict, holds the tick it was
taken at, and cannot be changed."""

import collections.abc
import copy
import json
import pickle

import pytest

import pixytrack
from conftest import FAST

KEYS = ["t", "x", "y", "theta", "e1", "e2", "e3", "mode", "sensors_valid", "cameras",
        "enc_left", "enc_right", "w_left_meas", "w_right_meas", "gyro", "x_odo", "y_odo",
        "theta_odo", "s", "cross_track", "heading_error", "curvature", "progress", "outcome"]


def sim(**overrides):
    return pixytrack.Simulation(
        pixytrack.Scenario.load("paper-fig5", set=dict(FAST, duration=1, **overrides))
    )


def test_an_observation_reads_as_the_documented_dict():
    s = sim()
    obs = s.step(wheels=(5.0, 6.0))
    assert isinstance(obs, pixytrack.Observation)
    assert isinstance(obs, collections.abc.Mapping)
    d = dict(obs)
    assert list(d) == KEYS == list(obs) == obs.keys()
    assert len(obs) == len(KEYS)
    assert obs.values() == [d[k] for k in KEYS]
    assert obs.items() == list(d.items())
    assert obs.to_dict() == d and d == obs and obs == d and not (obs != d)
    for k in KEYS:
        assert k in obs
        assert obs[k] == d[k] == getattr(obs, k) == obs.get(k)
        # A key built at run time (not the interned literal) finds the same value.
        assert obs["".join(list(k))] == d[k]
    assert obs["t"] == 0.017 and obs["mode"] == "three" and obs["outcome"] is None
    assert isinstance(obs["enc_left"], int) and isinstance(obs["x"], float)
    assert "nope" not in obs and 3 not in obs
    assert obs.get("nope") is None and obs.get("nope", 7) == 7
    with pytest.raises(KeyError, match="nope"):
        obs["nope"]
    with pytest.raises(KeyError):
        obs[3]
    with pytest.raises(AttributeError, match="no attribute 'nope'|no attribute \"nope\""):
        obs.nope
    # Equal to another observation of the same tick, not to one of another tick.
    assert obs == s.observe()
    assert obs != s.step(wheels=(5.0, 6.0))
    assert obs != {**d, "t": 1.0} and obs != {k: d[k] for k in KEYS[:-1]}
    assert obs != 3 and obs != [d]
    assert repr(obs).startswith("Observation({'t': 0.017, ")


def test_an_observation_cannot_be_changed_and_pickles_as_its_dict():
    obs = sim().step()
    with pytest.raises(TypeError):
        obs["t"] = 1.0
    with pytest.raises(AttributeError):
        obs.t = 1.0
    with pytest.raises(TypeError, match="unhashable"):
        hash(obs)
    back = pickle.loads(pickle.dumps(obs))
    assert type(back) is dict and back == obs
    assert copy.deepcopy(obs) == obs


def test_the_cameras_are_those_of_the_observed_tick():
    # The features are turned into dicts only when read: reading them after the simulation
    # has gone on must still give the observed tick's.
    s = sim()
    obs = s.step()
    at_the_tick = json.loads(s._features_json())
    for _ in range(20):
        s.step()
    assert json.loads(s._features_json()) != at_the_tick
    assert obs["cameras"] == at_the_tick
    # Made once: the same list at each read, and in dict(obs).
    assert obs["cameras"] is obs.cameras is dict(obs)["cameras"]
    # A list read (and changed) by the user counts in comparisons, as in a dict.
    other = s.observe()
    fresh = s.observe()
    assert other == fresh
    other["cameras"][0]["main"] = None
    assert other != fresh


def test_ticks_that_read_the_same_camera_frame_show_the_same_features():
    # Sensing at 20 Hz, control at 60 Hz: three control ticks read each camera frame.
    s = sim(**{"sensors.rate": 20})
    seen = []
    for _ in range(12):
        obs = s.step()
        assert obs["cameras"] == json.loads(s._features_json())
        seen.append(obs["cameras"][1]["timestamp_ms"])
    assert len(set(seen)) < len(seen)
    assert len(set(seen)) > 1


def test_truth_sensing_has_no_cameras():
    obs = sim(**{"sensors.model": "truth"}).step()
    assert obs["cameras"] is None and obs.cameras is None
    assert dict(obs)["cameras"] is None
