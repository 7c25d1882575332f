"""The steps a run took: the report's ``steps`` and the summary's lines."""

from __future__ import annotations

from collections.abc import Sequence

from systems.stepping.records import Step


def stepping_report(controller, root_context) -> dict:
    """The report's ``steps``: each step taken (trigger time, foot, planned
    landing point and reach, touch-down, the landed foot's tilt and slide
    from the controller's kinematics); nothing when stepping is off."""
    if not controller.HasSubsystemNamed("stepping"):
        return {}
    stage = controller.GetSubsystemByName("stepping")
    context = stage.GetMyContextFromRoot(root_context)
    return steps_section(stage.get_steps_output_port().Eval(context),
                         stage.get_steps_refused_output_port().Eval(context),
                         controller.contact_labels)


def steps_section(steps: Sequence[Step], refused: Sequence[float],
                  labels: Sequence[str]) -> dict:
    """The report's ``steps`` of the step stage's record: its ``steps`` and
    the times a step was ``refused``; ``labels`` name the contact sets."""
    return {"steps_refused_s": list(refused), "steps": [{
        "time_s": s.time, "foot": labels[s.foot], "landing_xy_m": list(s.landing),
        "reach_m": s.reach, "capturable": s.capturable, "touchdown_time_s": s.touchdown_time,
        "landed_xy_m": None if s.landed is None else list(s.landed),
        "tilt_deg": s.tilt_deg, "slide_m": s.slide} for s in steps]}


def steps_lines(report: dict) -> list[str]:
    """The run summary's lines for the steps taken and those refused."""
    lines = []
    for i, s in enumerate(report.get("steps", []), 1):
        x, y = s["landing_xy_m"]
        td = ("no touch-down" if s["touchdown_time_s"] is None
              else f"touch-down {s['touchdown_time_s']:.3f} s")
        lines.append(f"step {i}: {s['time_s']:.3f} s, {s['foot']} to ({x:.3f}, {y:.3f}) m, "
                     f"reach {s['reach_m']:.3f} m, {td}"
                     + ("" if s["capturable"] else
                        "; the capture point is not capturable within reach"))
    for t in report.get("steps_refused_s", []):
        lines.append(f"at {t:.3f} s the capture point left the support with the "
                     "episode's steps spent (controller.stepping.max_steps): no step")
    return lines
