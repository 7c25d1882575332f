"""The stage catalogue: every stage of the controller and of the station, once.

The controller Diagram adds the controller's stages in this order, each by
its name, and leaves out an optional stage that its scenario key switches
off; the ``faults`` vector holds the fault flag of every stage in the
diagram that has one, in this order; the assembly holds and logs
``TELEMETRY``; the inspector lists the stages by these names; and
docs/architecture.md's table is this one. tests/test_catalogue.py checks that
they agree.
"""

from __future__ import annotations

from dataclasses import dataclass

from hyon.scenario.schema import Scenario


@dataclass(frozen=True)
class Stage:
    name: str  # the system's name in its Diagram
    side: str  # "controller" or "station"
    # What it does, with the paper's numbers: the inspector's and the docs' line.
    role: str
    # The outputs of its Diagram (controller or station) that carry what it
    # gives the logs and the viewer.
    telemetry: tuple[str, ...] = ()
    fault: bool = True  # has a ``fault`` output (non-finite input, safe output)
    # The scenario's key whose ``enabled`` switches an optional stage.
    config_key: str = ""

    @property
    def optional(self) -> bool:
        return bool(self.config_key)

    def enabled(self, scenario: Scenario) -> bool:
        """Whether ``scenario`` has this stage in its diagram."""
        if not self.optional:
            return True
        config = scenario
        for part in self.config_key.split("."):
            config = getattr(config, part)
        return bool(config.enabled)


STAGES = (
    Stage("kinematics", "controller", "P1: CoM, contact points and J_S"),
    Stage("balancer", "controller", "appendix D (D.7-D.8): the user force f_u"),
    Stage("trunk_orientation", "controller",
          "a rotational spring-damper on the trunk: its moment N and joint torques",
          telemetry=("desired_moment",), config_key="controller.trunk"),
    Stage("cop_clamp", "controller", "P3, D.6, D.9: the desired GAF f_P and CoP r_P",
          telemetry=("desired_cop",)),
    Stage("upper_body_strategy", "controller",
          "past the CoP bound: part of the cut force kept, its moment N_u by the trunk",
          telemetry=("desired_moment",), config_key="controller.upper_body"),
    Stage("allocator", "controller", "P5 (eqs 22-24): the contact forces f_S",
          telemetry=("contact_forces", "allocation_status")),
    Stage("stepping", "controller",
          "P4: a capture-point step, the swing foot by a spring-damper",
          telemetry=("step_markers",), fault=False, config_key="controller.stepping"),
    Stage("torque_mapping", "controller", "P6 (eq 25): tau = J_S^T f_S - D qdot"),
    Stage("torque_servo", "station", "the hydraulic torque loop", fault=False),
    Stage("pushes", "station", "the scenario's scheduled pushes", telemetry=("push_force",),
          fault=False),
)

# The controller's outputs that the run holds from the last control tick,
# in the hold's order: the stages' telemetry, the moment the CoP carries
# (the trunk term's N plus the strategy's N_u; zero without the trunk term)
# and the fault flags.
TELEMETRY = ("contact_forces", "desired_cop", "desired_moment", "allocation_status", "faults")


def stage(name: str) -> Stage:
    """The catalogue's entry ``name``."""
    found = {s.name: s for s in STAGES}
    if name not in found:
        raise KeyError(f"no stage {name!r}; the stages: {', '.join(found)}")
    return found[name]


def controller_stages(scenario: Scenario) -> list[Stage]:
    """The controller's stages in ``scenario``'s diagram, in order."""
    return [s for s in STAGES if s.side == "controller" and s.enabled(scenario)]


def fault_stages(scenario: Scenario) -> list[str]:
    """The names of the ``faults`` vector's entries, in order."""
    return [s.name for s in controller_stages(scenario) if s.fault]


def stage_names(side: str | None = None) -> tuple[str, ...]:
    """Every stage's name (of one ``side``), optional ones included."""
    return tuple(s.name for s in STAGES if side in (None, s.side))
