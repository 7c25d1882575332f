"""Cost of the controller against the physics it drives.

    .venv/bin/python benchmarks/controller_benchmark.py [--duration 3] [--skip-memory]

Prints, from one run on this machine:
- the median and 90th-percentile cost per tick of each stage and of all stages
  together, taken inside running simulations of scenarios/stand.yaml and
  scenarios/hip_push.yaml: after every simulator step, each stage's current
  inputs are copied into a private context and its outputs (the servo: its
  discrete update) are evaluated and timed there;
- the wall time per simulated second of the full diagram, and of the same plant
  with the controller replaced by a C++ constant torque source (the
  physics-alone floor), and their ratio;
- the peak resident set size of one `hyon run scenarios/stand.yaml`.
"""

from __future__ import annotations

import argparse
import platform
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from hyon.loading import load_scenario  # noqa: E402
from hyon.station import STAGE_NAMES, make_station  # noqa: E402

SCENARIOS = ROOT / "scenarios"
# Read only by the logs (at the report's sample period), not every tick. The
# stages' fault flags and the allocation status are sampled every tick (by the
# logs' holds), so they are timed.
SAMPLED_PORTS = {"push_force"}


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


class StageTimer:
    """Times each stage on a private context fed with the live inputs."""

    def __init__(self, station, root_context):
        self._root = root_context
        self._last: dict[tuple[str, int], np.ndarray] = {}
        self._entries = []
        for name in STAGE_NAMES:
            system = station.stage(name)
            live = system.GetMyContextFromRoot(root_context)
            private = system.CreateDefaultContext()
            live_params = live.get_parameters()
            private.get_mutable_parameters().SetFrom(live_params)
            self._entries.append((name, system, live, private))
        self.samples: dict[str, list[float]] = {name: [] for name in STAGE_NAMES}
        self.samples["all stages"] = []

    def __call__(self, root_context) -> None:
        total = 0.0
        for name, system, live, private in self._entries:
            private.SetTime(live.get_time())
            for i in range(system.num_input_ports()):
                port = system.get_input_port(i)
                abstract = port.EvalAbstract(live)
                value = abstract.get_value()
                value = value.get_value() if hasattr(value, "get_value") else value
                # As in the simulation, an input that did not change (the
                # support phase's constants) leaves the stage's caches valid.
                key = (name, i)
                if key not in self._last or not np.array_equal(self._last[key], value):
                    self._last[key] = np.array(value, copy=True)
                    port.FixValue(private, abstract)
            if system.num_discrete_state_groups():
                private.get_mutable_discrete_state().SetFrom(live.get_discrete_state())
            start = time.perf_counter()
            if system.num_discrete_state_groups():
                system.EvalUniquePeriodicDiscreteUpdate(private)
            for j in range(system.num_output_ports()):
                port = system.get_output_port(j)
                if port.get_name() not in SAMPLED_PORTS:
                    port.EvalAbstract(private)
            elapsed = time.perf_counter() - start
            self.samples[name].append(elapsed)
            total += elapsed
        self.samples["all stages"].append(total)


def time_stages(scenario_name: str, duration: float) -> dict[str, list[float]]:
    scenario = load_scenario(SCENARIOS / scenario_name, f"{{duration: {duration}}}")
    station = make_station(scenario, SCENARIOS, scenario_name)
    simulator = Simulator(station.diagram)
    ApplySimulatorConfig(scenario.simulator_config, simulator)
    timer = StageTimer(station, simulator.get_context())

    def monitor(context):
        timer(context)
        from pydrake.systems.framework import EventStatus
        return EventStatus.Succeeded()

    simulator.set_monitor(monitor)
    simulator.AdvanceTo(duration)
    return timer.samples


# The stages' laws and their Drake kinematics, as the LeafSystems call them.
LAWS = (("kinematics", "systems.kinematics", "MultiContactKinematics._calc_frame"),
        ("balancer", "systems.balancer", "balancer_user_force"),
        ("cop_clamp", "systems.cop_clamp", "desired_gaf_and_cop"),
        ("allocator", "systems.allocator", "allocate"),
        ("torque_mapping", "systems.torque_mapping", "contact_torques"))


def time_laws_in_place(scenario_name: str, duration: float) -> dict[str, tuple[float, float]]:
    """Each law's median cost per call inside the running simulation, and the
    median of the same calls (recorded arguments) repeated back to back, where
    the processor's caches stay warm: (in place, warm) in seconds. The
    kinematics is timed with its plant calls, on its own context."""
    import importlib

    patched, calls, times = [], {}, {}
    for stage, module_name, attr in LAWS:
        owner = importlib.import_module(module_name)
        *path, name = attr.split(".")
        for part in path:
            owner = getattr(owner, part)
        original = getattr(owner, name)
        calls[stage], times[stage] = [], []

        def timed(*args, _f=original, _stage=stage):
            start = time.perf_counter()
            result = _f(*args)
            times[_stage].append(time.perf_counter() - start)
            calls[_stage].append(args)
            return result

        setattr(owner, name, timed)
        patched.append((stage, owner, name, original))
    try:
        scenario = load_scenario(SCENARIOS / scenario_name, f"{{duration: {duration}}}")
        station = make_station(scenario, SCENARIOS, scenario_name)
        simulator = Simulator(station.diagram)
        ApplySimulatorConfig(scenario.simulator_config, simulator)
        simulator.AdvanceTo(duration)
    finally:
        for _, owner, name, original in patched:
            setattr(owner, name, original)
    result = {}
    for stage, _, _, original in patched:
        warm = []
        for args in calls[stage][len(calls[stage]) // 2:][:500]:
            for _ in range(3):  # the last of three repeats: caches warm
                start = time.perf_counter()
                original(*args)
                elapsed = time.perf_counter() - start
            warm.append(elapsed)
        result[stage] = (float(np.median(times[stage])), float(np.median(warm)))
    return result


def wall_per_sim_second(scenario_name: str, duration: float, physics_only: bool) -> float:
    scenario = load_scenario(SCENARIOS / scenario_name, f"{{duration: {duration}}}")
    station = make_station(scenario, SCENARIOS, scenario_name)
    diagram = station.diagram
    if physics_only:
        diagram = physics_alone(scenario, station)
    simulator = Simulator(diagram)
    ApplySimulatorConfig(scenario.simulator_config, simulator)
    simulator.Initialize()
    start = time.perf_counter()
    simulator.AdvanceTo(duration)
    return (time.perf_counter() - start) / duration


def physics_alone(scenario, station):
    """The same plant, its actuation from a C++ constant source: the torques the
    controller asks for in the initial standing posture."""
    from pydrake.multibody.plant import AddMultibodyPlant

    from hyon.robot import add_robot, finalize_robot
    from hyon.station import add_ground

    context = station.diagram.CreateDefaultContext()
    mapping = station.stage("torque_mapping")
    tau0 = mapping.get_desired_torque_output_port().Eval(
        mapping.GetMyContextFromRoot(context)).copy()
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlant(scenario.plant_config, builder)
    instance = add_robot(plant, scenario.robot, SCENARIOS, "benchmark",
                         friction=scenario.ground.friction)
    add_ground(plant, scenario.ground.friction)
    plant.Finalize()
    finalize_robot(plant, scenario.robot, instance, "benchmark")
    source = builder.AddSystem(ConstantVectorSource(tau0))
    builder.Connect(source.get_output_port(), plant.get_actuation_input_port(instance))
    return builder.Build()


# Runs `hyon run` in this process and prints its peak resident set size: the
# kernel's high-water mark of this process's own memory (VmHWM). The rusage
# figures would also count the parent's pages the child held between fork and
# exec.
_RUN_AND_REPORT_PEAK = """
import sys
from hyon.cli import main
code = main(["run", sys.argv[1], "--quiet"])
peak = next(line for line in open("/proc/self/status") if line.startswith("VmHWM:"))
print(int(peak.split()[1]), file=sys.stderr)
sys.exit(code)
"""


def peak_rss_mb(scenario_name: str) -> float:
    done = subprocess.run([sys.executable, "-c", _RUN_AND_REPORT_PEAK,
                           str(SCENARIOS / scenario_name)], check=True, cwd=ROOT,
                          stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    return int(done.stderr.strip().splitlines()[-1]) / 1024.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=3.0,
                        help="simulated seconds per measurement")
    parser.add_argument("--skip-memory", action="store_true")
    args = parser.parse_args()

    print(f"machine: {cpu_model()}, {len(__import__('os').sched_getaffinity(0))} cores, "
          f"Python {platform.python_version()}")
    rows = {}
    for name in ("stand.yaml", "hip_push.yaml"):
        samples = time_stages(name, args.duration)
        for stage, values in samples.items():
            rows.setdefault(stage, []).extend(values)
    print(f"\ncost per tick inside stand.yaml + hip_push.yaml ({args.duration:g} s each), us")
    print(f"  {'stage':<16}{'median':>10}{'p90':>10}")
    for stage, values in rows.items():
        v = 1e6 * np.asarray(values)
        print(f"  {stage:<16}{np.median(v):>10.1f}{np.percentile(v, 90):>10.1f}")

    laws = time_laws_in_place("stand.yaml", args.duration)
    print(f"\neach stage's law per call in stand.yaml ({args.duration:g} s), us: inside the "
          "simulation, and the same calls repeated with warm caches")
    print(f"  {'law':<16}{'in place':>10}{'warm':>10}")
    for stage, (in_place, warm) in laws.items():
        print(f"  {stage:<16}{1e6 * in_place:>10.1f}{1e6 * warm:>10.1f}")
    print(f"  {'sum':<16}{1e6 * sum(v[0] for v in laws.values()):>10.1f}"
          f"{1e6 * sum(v[1] for v in laws.values()):>10.1f}")

    print("\nwall time per simulated second, s")
    print(f"  {'scenario':<16}{'full':>10}{'physics':>10}{'ratio':>8}")
    for name in ("stand.yaml", "hip_push.yaml"):
        full = wall_per_sim_second(name, args.duration, physics_only=False)
        floor = wall_per_sim_second(name, args.duration, physics_only=True)
        print(f"  {name:<16}{full:>10.3f}{floor:>10.3f}{full / floor:>8.2f}")

    if not args.skip_memory:
        print(f"\npeak resident memory of `hyon run scenarios/stand.yaml`: "
              f"{peak_rss_mb('stand.yaml'):.0f} MB")


if __name__ == "__main__":
    main()
