"""scenarios/lean_past_the_feet.yaml: the shipped humanoid leans on
lean_on_table.yaml's table with its CoM 5 cm in front of the toes, the right
hand carrying 20 % of the weight; the CoP clamp holds the CoP in the static
support region of the feet and the hand. Shortened to 5 s (the posture is
held from the start): the full 10 s run measured the CoM 50.2 mm in front of
the toes over its last 3 s, the hand's force 0.01 % over its share and the
forces summing to the weight within 1.4e-5 (docs/contacts.md)."""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml

from hyon.cli import main
from hyon.measure.logs import RunLog
from tests.conftest import SCENARIOS, run_logged
from tests.hand_share import check_hand_share

SHARE = 0.2
AHEAD = 0.05  # the CoM target's distance in front of the toes [m]


@pytest.fixture(scope="module")
def run(tmp_path_factory) -> tuple[dict, RunLog]:
    return run_logged(tmp_path_factory.mktemp("lean_past"), "lean_past_the_feet.yaml",
                      "{duration: 5.0}")


def test_it_stands_leaning_past_its_toes(run):
    report, log = run
    assert not report["fell"]
    assert report["min_com_height_m"] > 0.8
    assert all(b["max_lift_m"] < 1e-3 for b in report["contact_bodies"].values())
    assert all(n == 0 for n in report["faults"]["stage_fault_samples"].values())
    toes = np.max([log[k] for k in log.columns if k.startswith("point_x.") and "_foot.front" in k],
                  axis=0)
    last = log.t >= log.t[-1] - 3.0
    ahead = log["com_x"][last] - toes[last]
    # Measured 50.2 mm (std 0.02 mm): within 5 mm, a tenth of the lean and
    # half the clamp's margin; and past the toes at every sample.
    assert abs(ahead.mean() - AHEAD) < 0.005
    assert (log["com_x"] - toes).min() > 0.04


def test_the_hand_carries_its_share_and_the_forces_the_weight(run):
    report, _ = run
    # Measured 0.01 % over its share: asserted within 3.5 %, as lean_on_table's.
    check_hand_share(report, "right_hand", SHARE, within=0.035)


def test_a_posture_outside_the_region_is_refused(capsys):
    """The initial check takes the static support region of the feet and the
    hand with its share: with a share of 0 that is the feet's polygon, which
    the CoM, 5 cm past the toes, is outside."""
    contacts = yaml.safe_load((SCENARIOS / "lean_on_table.yaml").read_text())["robot"]["contacts"]
    contacts[2]["face"]["share"] = 0.0
    text = json.dumps({"robot": {"contacts": contacts}})
    assert main(["run", str(SCENARIOS / "lean_past_the_feet.yaml"), "--quiet",
                 "--scenario-text", text]) == 2
    error = capsys.readouterr().err.strip()
    assert len(error.splitlines()) == 1
    assert "key 'robot.contacts'" in error and "50 mm outside the static support region" in error
