"""Whole runs: the summary and the log as the CLI writes them."""

import json

import numpy as np
import pytest

import pixytrack
from conftest import FAST, cell, read_log, same, set_args

#: Summary keys that measure the wall clock, not the simulation.
WALL = {"wall_time", "real_time_factor"}


def test_run_returns_the_cli_summary_and_log(cli, tmp_path):
    overrides = dict(FAST, duration=2)
    out = tmp_path / "cli"
    cli("run", "paper-fig5", *set_args(overrides), "--out", out, "--no-video", "--no-plots", "-q")
    cols, rows = read_log(out / "log.csv")
    cli_summary = json.loads((out / "summary.json").read_text())

    summary, log = pixytrack.run(pixytrack.Scenario.load("paper-fig5", set=overrides))
    assert set(summary) == set(cli_summary)
    for k in set(summary) - WALL:
        assert summary[k] == cli_summary[k], k
    assert list(log.dtype.names) == cols
    assert len(log) == len(rows) == 121
    assert log["estimate_mode"].dtype.kind == "U" and log["enc_left"].dtype == np.int64
    for k, row in enumerate(rows):
        for c, text in zip(cols, row):
            v = log[c][k]
            v = v.item() if hasattr(v, "item") else v
            want = cell(text)
            if isinstance(v, bool) or isinstance(v, int):
                v = float(v)
            assert same(v, want), (k, c, v, text)


def test_run_writes_the_folder(tmp_path):
    out = tmp_path / "run"
    summary, log = pixytrack.run(
        pixytrack.Scenario.load("paper-fig5", set=dict(FAST, duration=1)), out=out
    )
    assert (out / "log.csv").exists() and (out / "summary.json").exists()
    assert (out / "plots").is_dir()
    assert json.loads((out / "summary.json").read_text())["outcome"] == summary["outcome"]
    cols, rows = read_log(out / "log.csv")
    assert len(rows) == len(log)


def test_run_takes_a_name_and_refuses_files_without_a_folder():
    with pytest.raises(ValueError, match="out="):
        pixytrack.run(pixytrack.Scenario.load("paper-fig5", set=FAST), mcap=True)
    with pytest.raises(ValueError, match="cannot read the scenario file"):
        pixytrack.run("no-such-scenario")


def test_run_as_a_data_frame():
    pd = pytest.importorskip("pandas")
    _, df = pixytrack.run(
        pixytrack.Scenario.load("paper-fig5", set=dict(FAST, duration=0.5)), as_frame=True
    )
    assert isinstance(df, pd.DataFrame) and len(df) == 31
