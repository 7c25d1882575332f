"""The live run beside Meshcat: the inspector's page of the controller's port
values, the reset control, the run-over message and the stop at a fall, in
headless Chromium where the page is involved."""

from __future__ import annotations

import argparse
import json
import re
import shutil
import threading
import time
import urllib.request

import msgpack
import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, Gain

import hyon.view.inspector as inspector_module
from hyon.sim.build import make_assembly
from hyon.sim.catalogue import STAGES
from hyon.sim.run import make_simulation, run
from hyon.view.inspector import Inspector, inspected_systems, walk
from hyon.view.live import LiveOptions, viewer_for
from hyon.view.session import RESET_BUTTON, RESET_KEY
from tests.browser import KEY_CODES, Page, chromium_or_skip
from tests.conftest import SCENARIOS, scenario

# The stages of a standing run: every one that is not optional.
STAGE_NAMES = tuple(s.name for s in STAGES if not s.optional)


def live_args(**changes) -> argparse.Namespace:
    """``hyon run --meshcat`` at full speed, as the command line gives it."""
    o = LiveOptions()
    values = dict(meshcat=True, html=None, realtime_rate=0.0, push_force=o.push_force,
                  push_duration=o.push_duration)
    values.update(changes)
    return argparse.Namespace(**values)


def start(text: str = "{}", **changes):
    """A live stand scenario, built and initialized as ``hyon run`` does."""
    sc = scenario("stand.yaml", text)
    viewer = viewer_for(live_args(**changes), sc)
    return (viewer, *initialized(sc, viewer))


def initialized(sc, viewer=None):
    """The station and its simulator, initialized as hyon.sim.run.run does."""
    return make_simulation(sc, SCENARIOS, "stand.yaml", viewer)


def _wait(condition, what: str, timeout_s: float = 60.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not condition():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.05)


_ROWS_JS = """[...document.querySelectorAll('#ports tr[data-port]')].map(r =>
  [r.dataset.port, Number(r.querySelector('.size').textContent),
   r.querySelector('.values').textContent])"""
_NODE_JS = """[...document.querySelectorAll('#diagram g.node.stage')].find(
  g => NODES[g.querySelector('title').textContent] === %r)"""


def shown(page: Page) -> dict:
    """What the inspector page shows: the time, the status, the chosen stage
    and each port's size and numbers."""
    status = page.eval("document.getElementById('status').textContent")
    match = re.match(r"t = ([0-9.]+) s: (.*)", status)
    rows = {port: (size, np.array([float(x) for x in text.split()]))
            for port, size, text in page.eval(_ROWS_JS)}
    return {"time": float(match.group(1)) if match else None,
            "message": match.group(2) if match else status,
            "chosen": page.eval("document.getElementById('chosen')?.textContent ?? ''"),
            "rows": rows}


def stage_paths(station) -> dict[str, str]:
    """Each stage's path in the diagram tree (as the page names it), by name."""
    return {path.rsplit("/", 1)[-1]: path for path in inspected_systems(
        station.diagram, STAGE_NAMES)[1]}


def system_names(diagram) -> set[str]:
    """The names of every system in the diagram tree."""
    return {name.rsplit("/", 1)[-1] for name, _ in walk(diagram)}


def port_values(system, root) -> dict:
    context = system.GetMyContextFromRoot(root)
    values = {}
    for kind, count, get in (("inputs", system.num_input_ports(), system.get_input_port),
                             ("outputs", system.num_output_ports(), system.get_output_port)):
        for i in range(count):
            port = get(i)
            values[f"{kind}/{port.get_name()}"] = (port.size(), port.Eval(context).copy())
    return values


def assert_shows(page_rows: dict, expected: dict) -> None:
    assert list(page_rows) == list(expected)
    for port, (size, value) in expected.items():
        assert page_rows[port][0] == size, port
        # The page writes six significant digits.
        np.testing.assert_allclose(page_rows[port][1], value, rtol=1e-5, atol=1e-300,
                                   err_msg=port)


def test_inspector_page_shows_the_chosen_stage_s_ports_as_they_change():
    viewer, station, simulator = start("{duration: 1.0}")
    root = simulator.get_context()
    paths = stage_paths(station)
    with Page(chromium_or_skip(), size=(1280, 800)) as page:
        page.open_document(viewer.inspector.url, "#diagram svg g.node.stage")
        stages = page.eval("[...document.querySelectorAll('#diagram g.node.stage')].map("
                           "g => NODES[g.querySelector('title').textContent])")
        assert sorted(stages) == sorted(paths[name] for name in STAGE_NAMES)
        page.click_element(_NODE_JS % paths["balancer"])  # a click on its box in the SVG
        _wait(lambda: shown(page)["chosen"] == paths["balancer"], "the balancer chosen")
        push = next(name for name in viewer.meshcat.GetButtonNames() if "left" in name)
        seen = []
        t = 0.0
        while t < 0.8:
            t += 0.04
            simulator.AdvanceTo(t)
            if abs(t - 0.2) < 1e-9:  # a push: the CoM moves, and so do the numbers
                viewer.meshcat._InjectWebsocketMessage(
                    msgpack.packb({"type": "button", "name": push}))
            now = shown(page)
            if now["rows"] and (not seen or now["time"] != seen[-1]["time"]):
                seen.append(now)
        times = [s["time"] for s in seen]
        print(f"inspector: {len(seen)} distinct snapshots shown over 0.8 s simulated")
        assert len(seen) >= 3 and times == sorted(times), times
        velocity = [s["rows"]["inputs/com_velocity"][1] for s in seen]
        assert np.abs(velocity[-1] - velocity[0]).max() > 1e-3  # m/s, after the push
        for s in seen:  # the chosen stage's every port, named, sized, every number
            assert s["rows"].keys() == port_values(station.stage("balancer"), root).keys()

        # The run's end: the last values, and the page says the run is over.
        simulator.AdvanceTo(1.0)
        viewer.session.after_run()
        _wait(lambda: shown(page)["message"].startswith("run over at 1.00 s"), "run over")
        assert_shows(shown(page)["rows"], port_values(station.stage("balancer"), root))
        # The stage list chooses too (it is the page where Graphviz is missing).
        servo_button = f"#stages button[data-system=\"{paths['torque_servo']}\"]"
        page.eval(f"document.querySelector('{servo_button}').click()")
        servo = port_values(station.stage("torque_servo"), root)
        # Stopped, the serving loop publishes what the page asks for.
        _wait(lambda: not viewer.session.serve_step() and shown(page)["rows"].keys()
              == servo.keys(), "the servo's ports")
        assert_shows(shown(page)["rows"], servo)
    viewer.inspector.close()


def test_snapshot_is_read_on_the_simulation_thread_at_most_every_period():
    viewer, station, simulator = start()
    inspector = viewer.inspector
    wall = time.monotonic()
    simulator.AdvanceTo(0.3)
    wall = time.monotonic() - wall
    assert 1 <= inspector.publications <= wall / inspector.period + 2

    def fetch(query: str = "") -> bytes:
        with urllib.request.urlopen(f"{inspector.url}snapshot.json{query}",
                                    timeout=10) as reply:
            return reply.read()

    allocator = stage_paths(station)["allocator"]
    first = fetch()
    assert json.loads(first)["systems"] == {}  # no stage asked for: none read
    time.sleep(3 * inspector.period)
    assert fetch(f"?system={allocator}") == first  # served as published: no port read
    inspector.publish(simulator.get_context(), "running", "running", force=True)
    snapshot = json.loads(fetch())
    assert list(snapshot["systems"]) == [allocator]  # what the page asked for
    assert snapshot["time"] == simulator.get_context().get_time()
    expected = port_values(station.stage("allocator"), simulator.get_context())
    got = {f"{kind}/{p['name']}": p for kind in ("inputs", "outputs")
           for p in snapshot["systems"][allocator][kind]}
    for port, (size, value) in expected.items():
        assert got[port]["size"] == size
        np.testing.assert_array_equal(got[port]["value"], value)
    inspector.close()


def test_nothing_is_added_when_not_live(tmp_path):
    sc = scenario("stand.yaml")
    # a replay (--html) takes no live-only option: those stay at their defaults
    replay = viewer_for(live_args(meshcat=False, html=str(tmp_path / "r.html"),
                                  realtime_rate=LiveOptions().realtime_rate), sc)
    assert replay.inspector is None
    station = make_assembly(sc, SCENARIOS, "stand.yaml", viewer=replay)
    simulator = Simulator(station.diagram)
    replay.prepare(simulator, station)
    assert simulator.get_monitor() is None and replay.session is None
    live, live_station, _ = start()
    names = system_names(station.diagram)
    live_names = system_names(live_station.diagram)
    # Live, the buttons' pushes take the place of the empty list of forces;
    # the inspector adds no system.
    assert live_names - names == {"live_pushes"} and names - live_names == {"no_live_pushes"}
    live.inspector.close()


def final_state(station, simulator) -> np.ndarray:
    plant = station.plant
    return plant.GetPositionsAndVelocities(plant.GetMyContextFromRoot(
        simulator.get_context())).copy()


def test_reset_control_restarts_the_whole_run_and_the_page_says_when_it_is_over():
    duration = 0.4
    viewer, station, simulator = start(f"{{duration: {duration}}}")
    meshcat, session = viewer.meshcat, viewer.session
    with Page(chromium_or_skip()) as page:
        page.open(meshcat.web_url(), ["/hyon/com"])
        page.open_controls()
        simulator.AdvanceTo(0.1)
        push = next(name for name in meshcat.GetButtonNames() if "right" in name)
        page.click_button(push)
        _wait(lambda: meshcat.GetButtonClicks(push) >= 1, "the push's click")
        simulator.AdvanceTo(duration)
        pushed = final_state(station, simulator)
        session.after_run()
        over = f"run over at {duration:.2f} s"
        _wait(lambda: any(n.startswith(over) for n in page.control_names()),
              "the run-over line in the page")
        runs = []
        for how in ("button", "key", "status line"):
            clicks = meshcat.GetButtonClicks(RESET_BUTTON)
            if how == "button":
                page.click_button(RESET_BUTTON)
            elif how == "key":
                page.eval("document.activeElement && document.activeElement.blur()")
                page.press_key(RESET_KEY, KEY_CODES[RESET_KEY])
            else:
                line = next(n for n in page.control_names() if n.startswith(over))
                clicks = meshcat.GetButtonClicks(line)
                page.click_button(line)
            target = RESET_BUTTON if how != "status line" else line
            _wait(lambda target=target, clicks=clicks: meshcat.GetButtonClicks(target) > clicks,
                  f"reset by {how}")
            assert session.serve_step(), how  # the run starts again, to its end
            # Under load the click was once seen again just after the new run
            # started (it stopped at 1 ms for a reset); the session then runs
            # again, as it does for any reset during a run.
            for _ in range(2):
                if session.stopped != "reset":
                    break
                assert session.serve_step(), how
            assert simulator.get_context().get_time() == pytest.approx(duration)
            log = station.measurement_logs.log.FindLog(simulator.get_context())
            assert log.sample_times()[0] == 0.0  # the logs restart too
            assert log.sample_times().size == pytest.approx(duration / 0.002 + 1, abs=1)
            runs.append(final_state(station, simulator))
            _wait(lambda: any(n.startswith(over) for n in page.control_names()),
                  f"run over again after the reset by {how}")
        assert not session.serve_step()  # no click, no run
    # Every restart is the same run, and the push of the first is gone.
    for again in runs[1:]:
        np.testing.assert_allclose(again, runs[0], rtol=0, atol=1e-12)
    assert np.abs(pushed - runs[0]).max() > 1e-3
    # The same as a run from a new Context, without the live view.
    fresh, fresh_simulator = initialized(scenario("stand.yaml", f"{{duration: {duration}}}"))
    fresh_simulator.AdvanceTo(duration)
    np.testing.assert_allclose(final_state(fresh, fresh_simulator), runs[0], rtol=0,
                               atol=1e-9)
    viewer.inspector.close()


def test_a_fall_stops_the_live_run_above_the_floor(capsys):
    push = "{body: pelvis, force: [0, 900, 0], start: 0.2, duration: 0.3}"
    sc = scenario("stand.yaml", f"{{duration: 4, pushes: [{push}]}}")
    viewer = viewer_for(live_args(), sc)
    result = run(scenario=sc, base_dir=SCENARIOS, where="stand.yaml", progress=False,
                 stop_on_fall=False, viewer=viewer)
    session, report = viewer.session, result.report
    context = session.simulator.get_context()
    assert session.stopped == "fell" and report["fell"]
    # Stopped within one poll (10 ms) of the report's fall time, long before the end.
    # The fall as the run's logs show it (hyon.measure.report.fall_time on every sample).
    fell_at, why = report["fall_time_s"], report["fall_reason"]
    assert fell_at is not None and why in ("CoM height", "base tilt")
    assert report["sim_time_s"] == pytest.approx(fell_at, abs=0.012)
    assert report["sim_time_s"] < 2.0
    # Nothing has gone through the floor: every body's origin is above it.
    plant = result.assembly.plant
    plant_context = plant.GetMyContextFromRoot(context)
    z = [plant.EvalBodyPoseInWorld(plant_context, plant.get_body(i)).translation()[2]
         for i in plant.GetBodyIndices(result.assembly.robot.instance)]
    assert min(z) > 0.0, min(z)
    session.after_run()
    # Drawn as it stopped: the CoM marker where the CoM is, not a frame before.
    packed = msgpack.unpackb(viewer.meshcat._GetPackedTransform("/hyon/com"))
    p_WCm = plant.CalcCenterOfMassPositionInWorld(plant_context,
                                                  [result.assembly.robot.instance])
    np.testing.assert_allclose(np.array(packed["matrix"]).reshape(4, 4).T[:3, 3], p_WCm,
                               atol=1e-6)
    line = f"fell at {report['sim_time_s']:.2f} s ({why}): stopped"
    assert any(n.startswith(line) for n in viewer.meshcat.GetButtonNames())
    assert f"live run 1: {line}" in capsys.readouterr().out
    viewer.inspector.close()


def test_a_reset_during_the_first_run_ends_it_there_and_runs_again():
    # at real time, so the run cannot end before the click however busy the machine
    sc = scenario("stand.yaml", "{duration: 6}")
    viewer = viewer_for(live_args(realtime_rate=1.0), sc)
    with Page(chromium_or_skip()) as page:
        page.open(viewer.url, [])

        def click_reset() -> None:  # in the browser only: Meshcat wants its own thread
            page.wait_for(lambda: RESET_BUTTON in page.control_names(), 120.0, "the reset")
            page.open_controls()
            time.sleep(2.0)  # some of the run's 3 s simulated
            page.click_button(RESET_BUTTON)

        clicker = threading.Thread(target=click_reset)
        clicker.start()
        try:
            result = run(scenario=sc, base_dir=SCENARIOS, where="stand.yaml",
                         progress=False, stop_on_fall=False, viewer=viewer)
        finally:
            clicker.join(timeout=120.0)
    stopped_at = result.report["sim_time_s"]
    print(f"reset during the first run: stopped at {stopped_at:.3f} s")
    assert viewer.stopped and viewer.session.stopped == "reset"
    assert 0.0 < stopped_at < 6.0 and not result.report["fell"]
    assert viewer.session.serve_step()  # runs again, now to the end
    assert viewer.session.simulator.get_context().get_time() == pytest.approx(6.0)
    assert viewer.session.status == "over"
    viewer.inspector.close()


def write_inspector_screenshot(png) -> None:
    """docs/inspector_view.png: the page with the balancer chosen, mid-run."""
    viewer, station, simulator = start("{duration: 1.0}")
    with Page(chromium_or_skip(), size=(1280, 900)) as page:
        page.open_document(viewer.inspector.url, "#diagram svg g.node.stage")
        page.click_element(_NODE_JS % stage_paths(station)["balancer"])
        simulator.AdvanceTo(0.5)
        viewer.inspector.publish(simulator.get_context(), "running", "running", force=True)
        _wait(lambda: shown(page)["time"] == 0.5, "the values at 0.5 s")
        page.eval("window.scrollTo(0, 0)")
        page.screenshot(png)
    viewer.inspector.close()


if __name__ == "__main__":
    from tests.conftest import ROOT

    write_inspector_screenshot(ROOT / "docs" / "inspector_view.png")
    print("wrote docs/inspector_view.png")


def nested_controller_diagram():
    """A root with a Diagram named "controller" holding two stages, and a
    third stage beside it: the layout the inspector must find either way."""
    inner = DiagramBuilder()
    balancer = inner.AddNamedSystem("balancer", Gain(2.0, 3))
    allocator = inner.AddNamedSystem("allocator", Gain(-1.0, 3))
    inner.Connect(balancer.get_output_port(), allocator.get_input_port())
    inner.ExportInput(balancer.get_input_port(), "state")
    inner.ExportOutput(allocator.get_output_port(), "desired_torque")
    builder = DiagramBuilder()
    source = builder.AddNamedSystem("state", ConstantVectorSource([1.0, 2.0, 3.0]))
    controller = builder.AddNamedSystem("controller", inner.Build())
    servo = builder.AddNamedSystem("torque_servo", Gain(0.5, 3))
    builder.Connect(source.get_output_port(), controller.get_input_port())
    builder.Connect(controller.get_output_port(), servo.get_input_port())
    root = builder.Build()
    root.set_name("hyon")
    return root


def test_inspector_finds_the_stages_inside_a_controller_diagram():
    root = nested_controller_diagram()
    controller, systems = inspected_systems(root, STAGE_NAMES)
    assert controller is not None and controller.get_name() == "controller"
    assert list(systems) == ["controller/balancer", "controller/allocator", "torque_servo"]
    inspector = Inspector()
    try:
        inspector.attach(root, STAGE_NAMES)
        with urllib.request.urlopen(inspector.url, timeout=10) as reply:
            page = reply.read().decode()
        if shutil.which("dot"):  # the controller's own Graphviz, its stages clickable
            nodes = json.loads(re.search(r"id='nodes'>(.*?)</script>", page).group(1))
            assert sorted(nodes.values()) == ["controller/allocator", "controller/balancer",
                                              "torque_servo"]
            drawn = set(re.findall(r"<title>(s\d+)</title>", page))
            assert {n for n, p in nodes.items() if p.startswith("controller/")} <= drawn
        context = root.CreateDefaultContext()
        urllib.request.urlopen(f"{inspector.url}snapshot.json?system=controller/allocator"
                               "&system=torque_servo", timeout=10).read()
        inspector.publish(context, "running", "running", force=True)
        with urllib.request.urlopen(f"{inspector.url}snapshot.json", timeout=10) as reply:
            snapshot = json.loads(reply.read())
        allocator = snapshot["systems"]["controller/allocator"]
        assert allocator["inputs"][0]["value"] == [2.0, 4.0, 6.0]
        assert allocator["outputs"][0]["value"] == [-2.0, -4.0, -6.0]
        assert snapshot["systems"]["torque_servo"]["outputs"][0]["value"] == [-1.0, -2.0, -3.0]
    finally:
        inspector.close()


def test_inspector_page_without_graphviz_lists_the_stages(monkeypatch):
    monkeypatch.setattr(inspector_module.shutil, "which", lambda name: None)
    inspector = Inspector()
    try:
        inspector.attach(nested_controller_diagram(), STAGE_NAMES)
        with urllib.request.urlopen(inspector.url, timeout=10) as reply:
            page = reply.read().decode()
        assert "<svg" not in page and "dot is not installed" in page
        for path in ("controller/balancer", "controller/allocator", "torque_servo"):
            assert f'data-system="{path}"' in page
    finally:
        inspector.close()
