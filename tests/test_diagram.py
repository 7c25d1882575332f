"""``hyon diagram``: the systems diagram, drawn by Graphviz, names every stage."""

from __future__ import annotations

import os
import shutil

import pytest

from hyon.cli import main
from hyon.sim.catalogue import STAGES
from tests.conftest import SCENARIOS

# The stages of a standing scenario: every one that is not optional.
STAGE_NAMES = tuple(s.name for s in STAGES if s.side == "controller" and not s.optional)

STAND = str(SCENARIOS / "stand.yaml")


def dot_or_skip() -> None:
    if shutil.which("dot") is None:
        message = ("Graphviz's dot is not installed (apt-get install graphviz, or "
                   "scripts/setup.sh --test as root)")
        if os.environ.get("CI"):
            pytest.fail(message)
        pytest.skip(message)


def test_diagram_svg_names_every_stage(tmp_path, capsys):
    dot_or_skip()
    svg = tmp_path / "d.svg"
    assert main(["diagram", STAND, "-o", str(svg)]) == 0
    assert f"wrote {svg}" in capsys.readouterr().out
    text = svg.read_text()
    assert text.lstrip().startswith("<?xml") and "<svg" in text
    for name in STAGE_NAMES:
        assert f"name={name}<" in text, name
    # the controller alone, titled by its scenario rather than Drake's number
    assert "<title>hyon controller: stand.yaml</title>" in text
    assert "name=station<" not in text and "name=sampled_telemetry<" not in text


def test_whole_diagram_shows_station_controller_and_logs(tmp_path):
    dot_or_skip()
    svg = tmp_path / "all.svg"
    assert main(["diagram", STAND, "--all", "-o", str(svg)]) == 0
    text = svg.read_text()
    assert "<title>hyon: stand.yaml</title>" in text
    for name in ("station", "controller", "torque_servo", "sampled_telemetry", "measurement_log",
                 *STAGE_NAMES):
        assert f"name={name}<" in text, name


def test_live_diagram_shows_the_meshcat_systems(tmp_path):
    dot_or_skip()
    svg = tmp_path / "live.svg"
    assert main(["diagram", STAND, "-o", str(svg), "--all", "--meshcat"]) == 0
    text = svg.read_text()
    for name in (*STAGE_NAMES, "live_pushes", "applied_forces", "balance_visualizer"):
        assert f"name={name}<" in text, name


def test_diagram_source_needs_no_graphviz(tmp_path):
    dot = tmp_path / "d.dot"
    assert main(["diagram", STAND, "-o", str(dot)]) == 0
    text = dot.read_text()
    assert text.startswith("digraph")
    for name in STAGE_NAMES:
        assert f"name={name}" in text, name


@pytest.mark.parametrize("output,words", [
    ("d.gif", ["d.gif", "svg"]),
    ("no/such/folder/d.svg", ["does not exist"]),
])
def test_bad_output_gives_one_line_error(tmp_path, capsys, output, words):
    assert main(["diagram", STAND, "-o", str(tmp_path / output)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("hyon: error: ")
    for word in words:
        assert word in err, (word, err)
