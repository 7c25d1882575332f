"""Meshcat: the recorded replay and the live page in a real (headless) browser,
the push buttons and the gain sliders acting on the running controller.

Run as a script (``.venv/bin/python -m tests.test_meshcat``) it writes
docs/live_view.png, the documentation's screenshot, with the same code.
"""

from __future__ import annotations

import base64
import re
import signal
import subprocess
import sys
import urllib.request
from dataclasses import dataclass
from pathlib import Path

import msgpack
import numpy as np
import pytest
from pydrake.geometry import Meshcat
from pydrake.systems.analysis import Simulator

from hyon.cli import main
from hyon.live import (
    DAMPING_SLIDER,
    KD_SLIDER,
    KP_SLIDER,
    PUSH_BUTTONS,
    PUSH_FORCE_SLIDER,
    LiveOptions,
    Viewer,
)
from hyon.station import Station, make_station
from hyon.visualization import MARKER_PATHS, ROBOT_PATH, contact_point_forces
from systems.balancer import balancer_user_force, support_center
from systems.torque_mapping import contact_torques
from tests.browser import changed_share, chromium_or_skip, control_names, load_page, scene_paths
from tests.conftest import ROOT, SCENARIOS, scenario

STAND = str(SCENARIOS / "stand.yaml")
DOCS_SCREENSHOT = ROOT / "docs" / "live_view.png"
# Share of the screenshot's pixels that must change when the robot is hidden.
ROBOT_SHARE = 0.01


def robot_path(station: Station) -> str:
    return f"{ROBOT_PATH}/{station.plant.GetModelInstanceName(station.robot.instance)}"


def press(meshcat: Meshcat, button: str) -> None:
    """What the browser sends when a button is clicked (or its key pressed)."""
    meshcat._InjectWebsocketMessage(msgpack.packb({"type": "button", "name": button}))


def slide(meshcat: Meshcat, slider: str, value: float) -> None:
    """What the browser sends when a slider is moved."""
    meshcat._InjectWebsocketMessage(msgpack.packb({"type": "slider", "name": slider,
                                                   "value": float(value)}))


@dataclass
class LiveSession:
    meshcat: Meshcat
    station: Station
    simulator: Simulator
    com: dict  # label -> CoM position at that moment
    standing: tuple  # (measured, desired) per-point ground forces while standing
    after_sliders: dict  # outputs and what they should be with the slider values


def run_live_session(meshcat: Meshcat) -> LiveSession:
    """The stand scenario live: pushes left, then forward, moves the sliders,
    and stops in the middle of a push to the right."""
    viewer = Viewer(meshcat, live=True, options=LiveOptions(realtime_rate=0.0))
    station = make_station(scenario("stand.yaml"), SCENARIOS, "stand.yaml", viewer=viewer)
    simulator = Simulator(station.diagram)
    viewer.prepare(simulator, station)
    simulator.Initialize()
    root = simulator.get_context()
    kinematics, balancer = station.stage("kinematics"), station.stage("balancer")
    torque_mapping = station.stage("torque_mapping")

    def com() -> np.ndarray:
        return kinematics.get_com_position_output_port().Eval(
            kinematics.GetMyContextFromRoot(root)).copy()

    marks = {}
    simulator.AdvanceTo(0.1)
    plant = station.plant
    p_WS = kinematics.get_contact_positions_output_port().Eval(
        kinematics.GetMyContextFromRoot(root)).reshape(-1, 3)
    measured, _ = contact_point_forces(
        plant.get_contact_results_output_port().Eval(plant.GetMyContextFromRoot(root)), p_WS,
        {int(plant.GetBodyByName(c.body, station.robot.instance).index()): i
         for i, c in enumerate(station.robot.contact_sets)},
        np.concatenate([np.full(len(c.p_BS), i)
                        for i, c in enumerate(station.robot.contact_sets)]))
    allocator = station.stage("allocator")
    desired = -allocator.get_contact_forces_output_port().Eval(
        allocator.GetMyContextFromRoot(root)).reshape(-1, 3)
    marks["left_before"] = com()
    press(meshcat, "push left")
    simulator.AdvanceTo(0.4)
    marks["left_after"] = com()
    press(meshcat, "push forward")
    simulator.AdvanceTo(0.7)
    marks["forward_after"] = com()

    kp, kd = balancer.get_gains(balancer.GetMyContextFromRoot(root))
    slide(meshcat, KP_SLIDER, 2 * kp)
    slide(meshcat, KD_SLIDER, 0.5 * kd)
    slide(meshcat, DAMPING_SLIDER, 3.0)
    simulator.AdvanceTo(0.702)
    k_ctx = kinematics.GetMyContextFromRoot(root)
    out = {port: kinematics.GetOutputPort(port).Eval(k_ctx).copy() for port in (
        "com_position", "com_velocity", "contact_positions", "joint_positions",
        "joint_velocities")}
    J_S = kinematics.get_contact_jacobian_output_port().Eval(k_ctx)
    b_ctx, t_ctx = balancer.GetMyContextFromRoot(root), torque_mapping.GetMyContextFromRoot(root)
    f_S = allocator.get_contact_forces_output_port().Eval(allocator.GetMyContextFromRoot(root))
    after = {
        "gains": (balancer.get_gains(b_ctx), np.array([2 * kp, 0.5 * kd])),
        "user_force": (balancer.get_user_force_output_port().Eval(b_ctx).copy(),
                       balancer_user_force(out["com_position"], out["com_velocity"],
                                           support_center(out["contact_positions"]
                                                          .reshape(-1, 3)),
                                           station.mass, 2 * kp, 0.5 * kd)),
        "damping": (torque_mapping.get_damping(t_ctx), 3.0 * station.robot.damping),
        "desired_torque": (
            torque_mapping.get_desired_torque_output_port().Eval(t_ctx).copy(),
            contact_torques(J_S, f_S, out["joint_positions"], out["joint_velocities"],
                            3.0 * station.robot.damping, station.robot.posture_stiffness,
                            station.robot.q0)),
    }
    press(meshcat, "push right")
    simulator.AdvanceTo(0.8)  # the push lasts 0.2 s: the arrow is on the page
    return LiveSession(meshcat, station, simulator, marks, (measured, desired), after)


@pytest.fixture(scope="module")
def live():
    return run_live_session(Meshcat())


def test_measured_and_desired_forces_are_comparable(live):
    measured, desired = live.standing
    weight = live.station.mass * 9.81
    # Both point up (a ground reaction) and carry the weight between them.
    assert measured[:, 2].sum() == pytest.approx(weight, rel=0.02)
    assert desired[:, 2].sum() == pytest.approx(weight, rel=0.02)
    assert np.all(desired[:, 2] > 0.0)
    assert np.abs(measured - desired).max() < 0.05 * weight


def test_button_pushes_move_the_com_their_way(live):
    c = live.com
    left = c["left_after"] - c["left_before"]
    assert left[1] > 0.005, left  # pushed left (+y, the robot faces +x)
    assert left[1] > 3 * abs(left[0])
    forward = c["forward_after"] - c["left_after"]
    assert forward[0] > 0.005, forward
    assert forward[0] > abs(forward[1])


def test_sliders_reach_the_controller_output(live):
    for name, (got, expected) in live.after_sliders.items():
        np.testing.assert_allclose(got, expected, rtol=1e-9, atol=1e-9, err_msg=name)


def test_live_paths_exist(live):
    m = live.meshcat
    for path in [*MARKER_PATHS, robot_path(live.station)]:
        assert m.HasPath(path), path
    assert m.HasPath("/hyon/pushes/0")  # the push to the right
    assert m.GetSliderValue(PUSH_FORCE_SLIDER) == pytest.approx(LiveOptions().push_force)


def shoot_live_page(live: LiveSession, png: Path, hidden_png: Path | None,
                    size=(960, 600)) -> str:
    """Screenshot of the live page (and one with the robot hidden); the DOM."""
    exe = chromium_or_skip()
    dom = load_page(exe, live.meshcat.web_url(), png, size, budget_ms=1500)
    if hidden_png is not None:
        path = robot_path(live.station)
        live.meshcat.SetProperty(path, "visible", False)
        try:
            load_page(exe, live.meshcat.web_url(), hidden_png, size, budget_ms=1500)
        finally:
            live.meshcat.SetProperty(path, "visible", True)
    return dom


def test_live_page_in_the_browser(live, tmp_path):
    png, hidden = tmp_path / "live.png", tmp_path / "hidden.png"
    dom = shoot_live_page(live, png, hidden)
    share = changed_share(png, hidden)
    print(f"live page: the robot covers {100 * share:.1f} % of the screenshot")
    assert share > ROBOT_SHARE
    paths = scene_paths(dom)
    for path in [*MARKER_PATHS, robot_path(live.station), "/hyon/pushes/0"]:
        assert path in paths, path
    controls = control_names(dom)
    for name in [*PUSH_BUTTONS, KP_SLIDER, KD_SLIDER, DAMPING_SLIDER, PUSH_FORCE_SLIDER]:
        assert name in controls, name


def embedded_paths(html: str) -> set[str]:
    """The scene paths named by the replay's embedded Meshcat commands."""
    paths = set()
    for blob in re.findall(r"data:application/octet-binary;base64,([A-Za-z0-9+/=]+)", html):
        command = msgpack.unpackb(base64.b64decode(blob), strict_map_key=False)
        if command.get("type") == "set_animation":
            paths.update(a["path"] for a in command["animations"])
        elif "path" in command:
            paths.add(command["path"])
    return paths


def test_html_replay_in_the_browser(tmp_path, capsys):
    html = tmp_path / "stand.html"
    code = main(["run", STAND, "--scenario-text", "{duration: 0.5}", "--html", str(html),
                 "--quiet"])
    assert code == 0
    assert "wrote" in capsys.readouterr().out
    text = html.read_text()
    print(f"replay: {len(text) / 1e6:.2f} MB")
    paths = embedded_paths(text)
    robot = f"{ROBOT_PATH}/hyon_humanoid"
    for path in [*MARKER_PATHS, robot]:
        assert any(p == path or p.startswith(path + "/") for p in paths), path

    exe = chromium_or_skip()
    png, hidden_png = tmp_path / "replay.png", tmp_path / "hidden.png"
    dom = load_page(exe, html.as_uri(), png, budget_ms=500)
    for path in [*MARKER_PATHS, robot]:
        assert path in scene_paths(dom), path
    # The same replay with the robot hidden, as its checkbox in the page does.
    hidden = tmp_path / "hidden.html"
    names = robot.strip("/").split("/")
    hidden.write_text(text.replace("</body>", "<script>setTimeout(() => viewer.set_property("
                                   f"{names!r}, 'visible', false), 100);</script></body>"))
    load_page(exe, hidden.as_uri(), hidden_png, budget_ms=500)
    share = changed_share(png, hidden_png)
    print(f"replay: the robot covers {100 * share:.1f} % of the screenshot")
    assert share > ROBOT_SHARE


def test_cli_meshcat_serves_until_interrupted():
    command = [sys.executable, "-m", "hyon", "run", STAND, "--meshcat", "--quiet",
               "--scenario-text", "{duration: 0.2}", "--realtime-rate", "2"]
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               text=True, cwd=ROOT)
    try:
        lines = []
        for line in process.stdout:
            lines.append(line)
            if line.startswith("serving"):
                break
        text = "".join(lines)
        url = re.search(r"Meshcat: (http://\S+)", text)
        assert url, text + process.stderr.read() if process.poll() is not None else text
        assert "simulated 0.20 s" in text
        with urllib.request.urlopen(url.group(1), timeout=10) as page:
            assert b"meshcat" in page.read().lower()
        assert process.poll() is None  # still serving
        process.send_signal(signal.SIGINT)
        assert process.wait(timeout=20) == 0
    finally:
        if process.poll() is None:
            process.kill()


def test_bad_live_options_give_one_line_errors(capsys):
    code = main(["run", STAND, "--meshcat", "--realtime-rate", "-1"])
    assert code == 2
    assert "--realtime-rate" in capsys.readouterr().err
    code = main(["run", STAND, "--html", "/no/such/folder/x.html"])
    assert code == 2
    assert "--html" in capsys.readouterr().err


if __name__ == "__main__":
    session = run_live_session(Meshcat())
    shoot_live_page(session, DOCS_SCREENSHOT, None, size=(1280, 800))
    print(f"wrote {DOCS_SCREENSHOT}")
