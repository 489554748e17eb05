"""The examples run, with a tiny budget (CI runs them here)."""

import re
import subprocess
import sys

from conftest import REPO

EXAMPLES = REPO / "bindings" / "python" / "examples"


def run(name, *args):
    p = subprocess.run(
        [sys.executable, str(EXAMPLES / name), *args], capture_output=True, text=True
    )
    assert p.returncode == 0, p.stderr
    return p.stdout


def test_tune_smc():
    out = run("tune_smc.py", "--fast", "--trials", "3", "--set", "duration=6")
    m = re.search(r"^(optuna|scipy|random search): best gains k1=\S+ k2=\S+ k3=\S+, "
                  r"settle time ([0-9.]+) s$", out, re.M)
    assert m, out
    assert 0 < float(m.group(2)) <= 12.0


def test_features_policy():
    out = run("features_policy.py", "--fast", "--set", "duration=8")
    m = re.search(r"^(\d+) steps, return (\S+), outcome (\w+), progress (\S+) m", out, re.M)
    assert m, out
    assert m.group(1) == "481" and m.group(3) == "ok"
    assert float(m.group(4)) > 4.0  # it follows the line: about 0.66 m/s for 8 s
