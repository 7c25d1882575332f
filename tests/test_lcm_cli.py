"""``hyon sim`` and ``hyon control``: bad input is one line on standard
error and a non-zero exit status, before anything runs."""

from __future__ import annotations

import pytest

from hyon.cli import main
from tests.conftest import SCENARIOS

STAND = str(SCENARIOS / "stand.yaml")
IMU = "{duration: 0.1, controller: {imu: {body: pelvis}}}"


def one_line_error(capsys, *argv) -> str:
    code = main(list(argv))
    err = capsys.readouterr().err
    assert code != 0
    lines = [line for line in err.splitlines() if line.startswith("hyon: error:")]
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


@pytest.mark.parametrize("argv, words", [
    (["sim", STAND, "--lcm", "tcp://localhost:1"], ["--lcm", "udpm://", "memq://"]),
    (["control", STAND, "--lcm", "udpm"], ["--lcm", "udpm://"]),
    (["sim", STAND, "--lcm", "memq://", "--timeout", "-1"], ["--timeout", "positive"]),
    (["control", STAND, "--lcm", "memq://", "--wait", "0"], ["--wait", "positive"]),
    (["sim", STAND, "--lcm", "memq://", "--timeout", "nan"], ["--timeout", "positive"]),
    (["sim", STAND, "--lcm", "memq://", "--channel-prefix", "a b"], ["--channel-prefix"]),
    (["sim", STAND, "--lcm", "memq://", "--report", "/no/such/folder/r.json"], ["--report"]),
    (["sim", STAND, "--lcm", "memq://", "--report", "r.txt"], ["--report", "json"]),
    (["sim", STAND, "--lcm", "memq://"], ["controller.imu.body", "estimated"]),
    (["control", STAND, "--lcm", "memq://"], ["controller.imu.body", "pelvis"]),
])
def test_bad_options_are_one_line_errors(capsys, argv, words):
    line = one_line_error(capsys, *argv)
    for word in words:
        assert word in line, line


@pytest.mark.parametrize("argv", [
    ["sim", STAND, "--timeout", "soon"],
    ["sim", STAND, "--lockstep", "--lockstep", "--wait", "1", "--wait", "2"],
    ["control", STAND, "--lockstep"],  # the station's option: the controller follows it
])
def test_malformed_options_exit_with_status_2(capsys, argv):
    with pytest.raises(SystemExit) as e:
        main(argv)
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and err.startswith("hyon: error:"), err


def test_no_controller_within_the_wait_is_one_line(capsys):
    line = one_line_error(capsys, "sim", str(SCENARIOS / "hip_push.yaml"), "--scenario-text",
                          IMU, "--lcm", "memq://", "--wait", "0.2", "--quiet")
    assert "--wait 0.2" in line and "hyon control" in line


def test_a_link_config_file_is_read_typed_and_the_command_line_overrides_it(tmp_path, capsys):
    from hyon.hardware.links import load_options

    path = tmp_path / "link.yaml"
    path.write_text("url: memq://\ntimeout: 0.25\nlockstep: true\n")
    options = load_options(str(path), {"timeout": 0.5, "wait": None})
    assert (options.url, options.timeout, options.lockstep, options.wait) == (
        "memq://", 0.5, True, 60.0)
    path.write_text("url: memq://\ntimeoutt: 0.25\n")
    line = one_line_error(capsys, "sim", STAND, "--link-config", str(path))
    assert "--link-config" in line and "timeoutt" in line and "valid keys" in line
    assert "channel_prefix" in line
    path.write_text("timeout: soon\n")
    line = one_line_error(capsys, "control", STAND, "--link-config", str(path))
    assert "--link-config" in line
