"""hyon sim --meshcat: the push buttons act on the station, whose controller
runs over LCM (memq:// here, in lockstep)."""

from __future__ import annotations

import msgpack
from pydrake.lcm import DrakeLcm

from hyon.hardware.controller_side import ControllerLoop, make_controller_process
from hyon.hardware.links import LinkOptions
from hyon.hardware.sim_run import run_station
from hyon.scenario.loading import read_scenario
from hyon.view.controls import PUSH_BUTTONS
from hyon.view.live import Viewer, quiet_meshcat
from tests.conftest import SCENARIOS

OPTIONS = LinkOptions(url="memq://", lockstep=True, timeout=5.0, wait=30.0)
TEXT = "{duration: 0.6, pushes: [], controller: {imu: {body: pelvis}}}"


def split_run(push_at: float | None):
    """stand.yaml split over memq://, Meshcat's push buttons on the station;
    ``push_at`` [s]: the left button pressed then."""
    loaded = read_scenario(SCENARIOS / "stand.yaml", TEXT)
    lcm = DrakeLcm("memq://")
    process = make_controller_process(loaded.scenario, SCENARIOS, "stand.yaml", lcm, OPTIONS)
    loop = ControllerLoop(process, lcm, OPTIONS)
    viewer = Viewer(quiet_meshcat(), pushes=True)
    left = next(name for name in PUSH_BUTTONS if "left" in name)

    def idle() -> None:
        nonlocal push_at
        loop.poll()
        if push_at is not None and loop.context.get_time() >= push_at:
            viewer.meshcat._InjectWebsocketMessage(msgpack.packb({"type": "button",
                                                                  "name": left}))
            push_at = None

    result = run_station(scenario=loaded.scenario, base_dir=SCENARIOS, where="stand.yaml",
                         lcm=lcm, options=OPTIONS, progress=False, viewer=viewer, idle=idle)
    return result, viewer


def test_the_stations_push_buttons_push_the_robot():
    still, viewer = split_run(None)
    diagram = still.process.assembly.diagram
    names = {system.get_name() for system in diagram.GetSystems()}
    assert "live_pushes" in names and "no_live_pushes" not in names
    assert set(PUSH_BUTTONS) <= set(viewer.meshcat.GetButtonNames())
    pushed, _ = split_run(0.1)
    assert not still.report["fell"] and not pushed.report["fell"]
    quiet = still.report["max_com_horizontal_error_m"]
    moved = pushed.report["max_com_horizontal_error_m"]
    # the buttons' default push, 150 N for 0.2 s, on the 93.7 kg robot's base
    assert quiet < 1e-3 and moved > 5.0 * quiet and moved > 2e-3, (quiet, moved)
