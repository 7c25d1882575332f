"""Meshcat: the live page and the recorded replay in a real (headless) browser,
and the page's push keys, buttons and sliders acting on the running controller.

Run as a script (``.venv/bin/python -m tests.test_meshcat``) it writes
docs/live_view.png, the documentation's screenshot, with the same code.
"""

from __future__ import annotations

import base64
import json
import logging
import os
import re
import signal
import subprocess
import sys
import tempfile
import time
import urllib.request
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import msgpack
import numpy as np
import pytest
from pydrake.geometry import Meshcat
from pydrake.systems.analysis import Simulator

from hyon.cli import main
from hyon.sim.build import Assembly, make_assembly
from hyon.view.controls import (
    DAMPING_SLIDER,
    KD_SLIDER,
    KP_SLIDER,
    PUSH_BUTTONS,
    PUSH_DURATION_SLIDER,
    PUSH_FORCE_SLIDER,
)
from hyon.view.live import LiveOptions, Viewer, quiet_meshcat
from hyon.view.markers import (
    MARKER_PATHS,
    ROBOT_PATH,
    VisualizationParams,
    contact_point_forces,
)
from hyon.view.session import RESET_BUTTON
from hyon.view.step_markers import STEP_MARKER_PATHS
from systems.balancer import balancer_user_force, support_center
from tests.browser import (
    KEY_CODES,
    Page,
    changed_pixels,
    changed_share,
    chromium_or_skip,
    find_chromium,
)
from tests.conftest import ROOT, SCENARIOS, scenario

STAND = str(SCENARIOS / "stand.yaml")
DOCS_SCREENSHOT = ROOT / "docs" / "live_view.png"
ROBOT = f"{ROBOT_PATH}/hyon_humanoid"  # the shipped model's instance
# Share of the screenshot's pixels that must change when the robot is hidden.
ROBOT_SHARE = 0.01
ROBOT_ALPHA_SLIDER = "visualizer \N{GREEK SMALL LETTER ALPHA}"  # MeshcatVisualizer's
# The CoM sphere (3 cm) seen from the default camera covers some 200 pixels.
COM_PIXELS = 50


class Injected:
    """Without a browser: the messages a browser sends to Meshcat."""

    def __init__(self, meshcat: Meshcat):
        self._meshcat = meshcat

    def _send(self, message: dict) -> None:
        self._meshcat._InjectWebsocketMessage(msgpack.packb(message))

    def press_key(self, button: str) -> None:
        self._send({"type": "button", "name": button})

    click_button = press_key

    def set_slider(self, name: str, value: float) -> None:
        self._send({"type": "slider", "name": name, "value": float(value)})


class InBrowser:
    """The same through the page: a key press, a click, typing in a slider."""

    def __init__(self, page: Page):
        self.page = page

    def press_key(self, button: str) -> None:
        key = PUSH_BUTTONS[button][0]
        self.page.press_key(key, KEY_CODES[key])

    def click_button(self, button: str) -> None:
        self.page.click_button(button)

    def set_slider(self, name: str, value: float) -> None:
        self.page.set_slider(name, value)


@dataclass
class LiveSession:
    meshcat: Meshcat
    station: Assembly
    through_browser: bool
    com: dict = field(default_factory=dict)  # CoM positions at the session's marks
    standing: tuple = ()  # (measured, desired) per-point ground forces while standing
    after_sliders: dict = field(default_factory=dict)  # (output, expected) pairs
    paths: set = field(default_factory=set)  # the page's scene paths
    controls: set = field(default_factory=set)  # the page's control names
    robot_share: float = 0.0  # of the screenshot's pixels, from hiding the robot
    # Pixels of the CoM sphere inside the opaque robot: drawn on top, and
    # with three.js's depth test as any other object.
    com_pixels: dict = field(default_factory=dict)


def run_live_session(meshcat: Meshcat, page: Page | None, screenshot: Path | None = None
                     ) -> LiveSession:
    """The stand scenario live: a push right (its key), forward (its button),
    the gain and damping sliders moved, then a screenshot halfway through a
    push to the left. With ``page`` everything goes through the browser."""
    viewer = Viewer(meshcat, live=True, options=LiveOptions(realtime_rate=0.0))
    station = make_assembly(scenario("stand.yaml"), SCENARIOS, "stand.yaml", viewer=viewer)
    simulator = Simulator(station.diagram)
    viewer.prepare(simulator, station)
    simulator.Initialize()
    session = LiveSession(meshcat, station, page is not None)
    user = InBrowser(page) if page else Injected(meshcat)
    if page:
        page.open(meshcat.web_url(), [*MARKER_PATHS, ROBOT])
    root = simulator.get_context()
    kinematics, balancer = station.stage("kinematics"), station.stage("balancer")
    allocator, torque_mapping = station.stage("allocator"), station.stage("torque_mapping")

    def com() -> np.ndarray:
        return kinematics.get_com_position_output_port().Eval(
            kinematics.GetMyContextFromRoot(root)).copy()

    def push(how, button: str) -> None:
        clicks = meshcat.GetButtonClicks(button)
        how(button)  # the click reaches Meshcat on its own thread
        _wait(lambda: meshcat.GetButtonClicks(button) > clicks, f"a click of {button!r}")

    simulator.AdvanceTo(0.1)
    plant, robot = station.plant, station.robot
    p_WS = kinematics.get_contact_positions_output_port().Eval(
        kinematics.GetMyContextFromRoot(root)).reshape(-1, 3)
    measured, _ = contact_point_forces(
        plant.get_contact_results_output_port().Eval(plant.GetMyContextFromRoot(root)), p_WS,
        {int(plant.GetBodyByName(c.body, robot.instance).index()): i
         for i, c in enumerate(robot.contact_sets)},
        np.concatenate([np.full(len(c.p_BS), i) for i, c in enumerate(robot.contact_sets)]))
    desired = -allocator.get_contact_forces_output_port().Eval(
        allocator.GetMyContextFromRoot(root)).reshape(-1, 3)
    session.standing = (measured, desired)

    session.com["right_before"] = com()
    push(user.press_key, button("right"))
    simulator.AdvanceTo(0.4)
    session.com["right_after"] = com()
    push(user.click_button, button("forward"))
    simulator.AdvanceTo(0.7)
    session.com["forward_after"] = com()

    kp, kd = balancer.get_gains(balancer.GetMyContextFromRoot(root))
    targets = {KP_SLIDER: 2 * kp, KD_SLIDER: 0.5 * kd, DAMPING_SLIDER: 3.0}
    for name, value in targets.items():
        user.set_slider(name, value)
    _wait(lambda: all(meshcat.GetSliderValue(n) == pytest.approx(v)
                      for n, v in targets.items()), "the sliders' values")
    kp, kd, scale = (meshcat.GetSliderValue(n) for n in targets)
    simulator.AdvanceTo(0.702)
    k_ctx = kinematics.GetMyContextFromRoot(root)
    k = {port: kinematics.GetOutputPort(port).Eval(k_ctx).copy() for port in (
        "com_position", "com_velocity", "contact_positions")}
    b_ctx = balancer.GetMyContextFromRoot(root)
    t_ctx = torque_mapping.GetMyMutableContextFromRoot(root)
    p_target = support_center(k["contact_positions"].reshape(-1, 3))
    tau = torque_mapping.get_desired_torque_output_port()
    with_slider = tau.Eval(t_ctx).copy()
    torque_mapping.set_damping(t_ctx, robot.damping)  # as if the slider had not moved
    without = tau.Eval(t_ctx).copy()
    torque_mapping.set_damping(t_ctx, scale * robot.damping)
    session.after_sliders = {
        "gains": (balancer.get_gains(b_ctx), np.array([kp, kd])),
        "user_force": (balancer.get_user_force_output_port().Eval(b_ctx).copy(),
                       balancer_user_force(k["com_position"], k["com_velocity"], p_target,
                                           station.mass, kp, kd)),
        "damping": (torque_mapping.get_damping(t_ctx), scale * robot.damping),
        # The joints move after the pushes: more damping, other torques.
        "desired_torque_changed": (np.abs(with_slider - without).max() > 1e-3, True),
    }
    push(user.press_key, button("left"))
    simulator.AdvanceTo(0.8)  # halfway: the push's arrow is drawn

    if page:
        _wait(lambda: _page_shows_push(page), "the push arrow in the page")
        session.paths, session.controls = page.scene_paths(), page.control_names()
        page.open_controls()
        with tempfile.TemporaryDirectory() as folder:
            png, hidden = screenshot or Path(folder) / "live.png", Path(folder) / "hidden.png"
            page.screenshot(png)
            page.set_visible(ROBOT, False)
            page.screenshot(hidden)
            page.set_visible(ROBOT, True)
            session.robot_share = changed_share(png, hidden)
            session.com_pixels = com_pixels_inside_the_robot(page, Path(folder))
    return session


def com_pixels_inside_the_robot(page: Page, folder: Path) -> dict:
    """The pixels that hiding the CoM sphere changes, with the robot opaque:
    as drawn, and with the depth test switched back on."""
    page.set_slider(ROBOT_ALPHA_SLIDER, 1.0)
    mesh = json.dumps(["hyon", "com", "<object>"])
    pixels = {}
    for how, depth_test in (("on top", False), ("depth tested", True)):
        page.eval(f"viewer.set_property({mesh}, 'material.depthTest', {json.dumps(depth_test)})")
        page.set_visible("/hyon/com", True)
        page.screenshot(folder / "com.png")
        page.set_visible("/hyon/com", False)
        page.screenshot(folder / "no_com.png")
        pixels[how] = int(changed_pixels(folder / "com.png", folder / "no_com.png").sum())
    page.eval(f"viewer.set_property({mesh}, 'material.depthTest', false)")
    page.set_visible("/hyon/com", True)
    page.set_slider(ROBOT_ALPHA_SLIDER, VisualizationParams().robot_alpha)
    return pixels


def button(direction: str) -> str:
    return next(name for name in PUSH_BUTTONS if name.split()[1] == direction)


def _page_shows_push(page: Page) -> bool:
    return bool(page.eval("viewer.scene_tree.find(['hyon', 'pushes', '0']).object.visible"))


def _wait(condition, what: str, timeout_s: float = 20.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not condition():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.05)


@pytest.fixture(scope="module")
def live():
    meshcat = quiet_meshcat()
    exe = find_chromium()
    if exe is None:
        yield run_live_session(meshcat, None)
        return
    with Page(exe) as page:
        yield run_live_session(meshcat, page)


def test_measured_and_desired_forces_are_comparable(live):
    measured, desired = live.standing
    weight = live.station.mass * 9.81
    # Both are ground reactions (up) and carry the weight between them.
    assert measured[:, 2].sum() == pytest.approx(weight, rel=0.02)
    assert desired[:, 2].sum() == pytest.approx(weight, rel=0.02)
    assert np.all(desired[:, 2] > 0.0)
    assert np.abs(measured - desired).max() < 0.05 * weight


def test_push_key_and_button_move_the_com_their_way(live):
    c = live.com
    right = c["right_after"] - c["right_before"]
    assert right[1] < -0.005, right  # pushed right (-y, the robot faces +x)
    assert -right[1] > 3 * abs(right[0])
    forward = c["forward_after"] - c["right_after"]
    assert forward[0] > 0.005, forward
    assert forward[0] > abs(forward[1])


def test_sliders_reach_the_controller_output(live):
    for name, (got, expected) in live.after_sliders.items():
        np.testing.assert_allclose(got, expected, rtol=1e-9, atol=1e-9, err_msg=name)


def test_meshcat_has_every_path_and_control(live):
    m = live.meshcat
    for path in [*MARKER_PATHS, ROBOT, "/hyon/pushes/0"]:
        assert m.HasPath(path), path
    assert m.GetSliderValue(PUSH_FORCE_SLIDER) == pytest.approx(LiveOptions().push_force)
    assert m.GetSliderValue(PUSH_DURATION_SLIDER) == pytest.approx(LiveOptions().push_duration)
    assert set(PUSH_BUTTONS) <= set(m.GetButtonNames())


def test_live_page_in_the_browser(live):
    chromium_or_skip()
    assert live.through_browser
    print(f"live page: the robot covers {100 * live.robot_share:.1f} % of the screenshot")
    assert live.robot_share > ROBOT_SHARE
    for path in [*MARKER_PATHS, ROBOT, "/hyon/pushes/0",
                 "/hyon/desired_force/left_foot/front_outer",
                 "/hyon/measured_force/right_foot/back_inner"]:
        assert path in live.paths, path
    for name in [*PUSH_BUTTONS, KP_SLIDER, KD_SLIDER, DAMPING_SLIDER, PUSH_FORCE_SLIDER,
                 PUSH_DURATION_SLIDER, RESET_BUTTON]:
        assert name in live.controls, name


def test_com_marker_is_seen_through_the_robot(live):
    chromium_or_skip()
    pixels = live.com_pixels
    print(f"CoM sphere inside the opaque robot: {pixels} pixels")
    assert pixels["on top"] > COM_PIXELS
    assert pixels["depth tested"] < 0.2 * pixels["on top"]  # it is inside the pelvis


def embedded_commands(html: str) -> list[dict]:
    """The Meshcat commands embedded in a replay file."""
    return [msgpack.unpackb(base64.b64decode(blob), strict_map_key=False) for blob in
            re.findall(r"data:application/octet-binary;base64,([A-Za-z0-9+/=]+)", html)]


def test_html_replay_in_the_browser(tmp_path, capsys, caplog):
    html = tmp_path / "stand.html"
    push = "{body: pelvis, force: [0, 100, 0], start: 0.2, duration: 0.15}"
    with caplog.at_level(logging.INFO, logger="drake"):
        code = main(["run", STAND, "--scenario-text", f"{{duration: 0.5, pushes: [{push}]}}",
                     "--html", str(html), "--quiet"])
    assert code == 0
    out = capsys.readouterr().out
    assert f"wrote {html}" in out
    # Nothing is served: no URL, and not Drake's "Meshcat listening" line either.
    assert "http://" not in out
    assert not [r for r in caplog.records if "listening" in r.getMessage()], caplog.text
    text = html.read_text()
    print(f"replay: {len(text) / 1e6:.2f} MB")
    commands = embedded_commands(text)
    paths = {c["path"] for c in commands if "path" in c}
    for path in [*MARKER_PATHS, ROBOT]:
        assert any(p == path or p.startswith(path + "/") for p in paths), path
    # The recording: every marker moves, and the push shows only while it acts.
    animation = next(c for c in commands if c["type"] == "set_animation")
    tracks = {(a["path"], t["name"]): t["keys"] for a in animation["animations"]
              for t in a["clip"]["tracks"]}
    fps = animation["animations"][0]["clip"]["fps"]
    assert len(tracks[("/hyon/com", ".position")]) > 0.4 * fps
    shown = [(k["time"] / fps, k["value"]) for k in tracks[("/hyon/pushes/0", ".visible")]]
    assert shown == [(0.0, False), (pytest.approx(0.2, abs=1.5 / fps), True),
                     (pytest.approx(0.35, abs=1.5 / fps), False)], shown
    # No trunk term: no moment drawn, and the CMP of the desired contact
    # forces is the desired CoP (D.6) at every frame.
    assert [k["value"] for k in tracks[("/hyon/desired_moment", ".visible")]] == [False]
    np.testing.assert_allclose(positions(tracks, "/hyon/cmp"),
                               positions(tracks, "/hyon/desired_cop"), atol=1e-6)
    # The CoM is drawn on top of the robot in the replay too.
    on_top = {(c["path"], c["property"]): c["value"] for c in commands
              if c["type"] == "set_property" and c["path"].startswith("/hyon/com")}
    assert on_top[("/hyon/com/<object>", "material.depthTest")] is False

    with Page(chromium_or_skip()) as page:
        page.open(html.as_uri(), [*MARKER_PATHS, ROBOT])
        page.screenshot(tmp_path / "replay.png")
        page.set_visible(ROBOT, False)
        page.screenshot(tmp_path / "hidden.png")
    share = changed_share(tmp_path / "replay.png", tmp_path / "hidden.png")
    print(f"replay: the robot covers {100 * share:.1f} % of the screenshot")
    assert share > ROBOT_SHARE


def positions(tracks: dict, path: str) -> np.ndarray:
    """The recorded positions of the marker at ``path``, frame by frame."""
    return np.array([k["value"] for k in tracks[(path, ".position")]])


def test_replay_draws_the_moment_at_the_com_and_the_cmp_beside_the_cop(tmp_path):
    html = tmp_path / "trunk.html"
    trunk = "{duration: 0.3, controller: {trunk: {enabled: true, body: torso}}}"
    assert main(["run", STAND, "--scenario-text", trunk, "--html", str(html), "--quiet"]) == 0
    commands = embedded_commands(html.read_text())
    animation = next(c for c in commands if c["type"] == "set_animation")
    tracks = {(a["path"], t["name"]): t["keys"] for a in animation["animations"]
              for t in a["clip"]["tracks"]}
    frames = {k["time"]: k["value"] for k in tracks[("/hyon/com", ".position")]}
    arrow = tracks[("/hyon/desired_moment", ".position")]
    assert len(arrow) > 0.5 * len(frames)  # the trunk term acts
    for k in arrow:  # the arrow starts at the CoM
        np.testing.assert_allclose(k["value"], frames[k["time"]], atol=1e-12)
    cmp, cop = positions(tracks, "/hyon/cmp"), positions(tracks, "/hyon/desired_cop")
    np.testing.assert_allclose(cmp[:, 2], cop[:, 2], atol=1e-12)  # both on the ground
    # at rest the trunk term asks no moment: the CMP is the CoP; then it moves the CoP
    np.testing.assert_allclose(cmp[0], cop[0], atol=1e-9)
    assert np.abs(cmp[1:, :2] - cop[1:, :2]).max() > 1e-4


def test_cli_meshcat_serves_until_interrupted():
    command = [sys.executable, "-m", "hyon", "run", STAND, "--meshcat", "--quiet",
               "--scenario-text", "{duration: 0.2}", "--realtime-rate", "2"]
    # faulthandler: should it not exit, SIGABRT dumps every thread's stack.
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               text=True, cwd=ROOT, env={**os.environ, "PYTHONFAULTHANDLER": "1"})
    try:
        lines = []
        for line in process.stdout:
            lines.append(line)
            if line.startswith("serving"):
                break
        text = "".join(lines)
        url = re.search(r"Meshcat: (http://\S+)", text)
        assert url and "simulated 0.20 s" in text, text
        assert "live run 1: run over at 0.20 s" in text, text
        with urllib.request.urlopen(url.group(1), timeout=10) as page:
            assert b"meshcat" in page.read().lower()
        inspector = re.search(r"diagram: (http://127\.0\.0\.1:\d+/)", text)
        assert inspector, text
        with urllib.request.urlopen(inspector.group(1), timeout=10) as page:
            body = page.read()
        assert b"hyon: the controller, live" in body and b"<svg" in body
        assert process.poll() is None  # still serving
        # Ctrl+C, pressed again while it has not stopped: in 2 of 5 full-suite
        # runs one SIGINT left the serving loop running for 20 s (not seen alone).
        for presses in range(1, 5):
            process.send_signal(signal.SIGINT)
            try:
                out, err = process.communicate(timeout=5)
                if presses > 1:  # said in the run's warnings summary
                    warnings.warn(f"hyon run --meshcat stopped at Ctrl+C number {presses}",
                                  stacklevel=1)
                break
            except subprocess.TimeoutExpired:
                continue
        else:
            process.send_signal(signal.SIGABRT)
            out, err = process.communicate(timeout=20)
            pytest.fail(f"no exit 20 s after Ctrl+C; its threads:\n{err[-6000:]}")
        assert process.returncode == 0, err
        # Meshcat's URL once, and not Drake's own line beside it.
        everything = text + out + err
        assert everything.count(url.group(1)) == 1, everything
        assert "listening" not in everything, everything
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()


def test_bad_live_options_give_one_line_errors(capsys):
    assert main(["run", STAND, "--meshcat", "--realtime-rate", "-1"]) == 2
    assert "--realtime-rate" in capsys.readouterr().err
    assert main(["run", STAND, "--html", "/no/such/folder/x.html"]) == 2
    assert "--html" in capsys.readouterr().err


if __name__ == "__main__":
    with Page(chromium_or_skip(), size=(1280, 800)) as browser:
        run_live_session(quiet_meshcat(), browser, DOCS_SCREENSHOT)
    print(f"wrote {DOCS_SCREENSHOT}")


def test_replay_draws_the_capture_point_the_footstep_and_the_swing_target(tmp_path):
    """step_push.yaml in a replay: the capture point throughout, the planned
    footstep and the swing target only during the swing; the footstep ahead
    of the toes on the ground, the target carried from the foot to it; the
    page has every path."""
    html = tmp_path / "step.html"
    assert main(["run", str(SCENARIOS / "step_push.yaml"), "--scenario-text",
                 "{duration: 1.2}", "--html", str(html), "--quiet"]) == 0
    commands = embedded_commands(html.read_text())
    animation = next(c for c in commands if c["type"] == "set_animation")
    tracks = {(a["path"], t["name"]): t["keys"] for a in animation["animations"]
              for t in a["clip"]["tracks"]}
    fps = animation["animations"][0]["clip"]["fps"]
    xi = positions(tracks, "/hyon/capture_point")
    assert len(xi) > 1.0 * fps and xi[:, 0].max() > 0.15  # it leaves the toes (x 0.15)
    swing = {}
    for path in ("/hyon/planned_footstep", "/hyon/swing_target"):
        shown = [(k["time"] / fps, k["value"]) for k in tracks[(path, ".visible")]]
        assert [v for _, v in shown] == [False, True, False], shown  # during the swing only
        swing[path] = (shown[1][0], shown[2][0])
    start, end = swing["/hyon/planned_footstep"]
    assert 0.5 < start < end < 1.2  # after the push began, before the end
    footstep = positions(tracks, "/hyon/planned_footstep")
    target = positions(tracks, "/hyon/swing_target")
    assert np.all(footstep[:, 0] > 0.15) and np.allclose(footstep[:, 2], footstep[0, 2])
    assert np.linalg.norm(target[-1, :2] - footstep[-1, :2]) < 0.01  # reached it
    assert np.linalg.norm(target[0, :2] - footstep[-1, :2]) > 0.1  # from the foot
    with Page(chromium_or_skip()) as page:
        page.open(html.as_uri(), [*STEP_MARKER_PATHS, ROBOT])
