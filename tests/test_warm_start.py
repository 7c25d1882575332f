"""The whole wrench started from the last tick's active faces
(systems/allocation/wrench/warm_start.py, and the allocator keeping them in its
Context): the same forces as a cold solution, whatever the faces given."""

from __future__ import annotations

import numpy as np
import pytest

from systems.allocation.allocator import Allocator
from systems.allocation.wrench.request import least_norm_normal_gaf
from systems.allocation.wrench.warm_start import WarmWrench
from systems.allocation.wrench.whole_wrench import (
    LoadShare,
    WrenchStatus,
    pyramids_from_normals,
    whole_wrench_allocation,
)
from tests.test_whole_wrench import contact_set, random_feasible_forces, wrench

# Both solutions are the unique optimum, each exact to the solver's TOL (1e-11
# of the request's scale): they agree to a few of those.
AGREE = 1e-9


def problem(rng: np.random.Generator):
    """A random contact set, weights, tangential weights and a load share, and
    a wrench that forces inside the pyramids produce."""
    p, pyr, p_WC = contact_set(rng)
    k = len(p)
    w = rng.uniform(0.5, 2.0, k)
    c_t = np.where(np.arange(k) < 4, rng.uniform(1.0, 20.0), 1.0) if rng.random() < 0.5 \
        else None
    f_true = random_feasible_forces(rng, pyr)
    target = wrench(p, p_WC, f_true)
    share = float(np.sum(pyr.n_W[:4] * f_true[:4])) / target[2]
    return p, pyr, p_WC, w, c_t, (LoadShare((0, 1, 2, 3), share),), target


def cold(p, pyr, p_WC, w, c_t, shares, target):
    return whole_wrench_allocation(p, pyr, p_WC, target[:3], target[3:], w, shares=shares,
                                   tangential_weights=c_t)


def solved_from(warm: WarmWrench, p, p_WC, f_P, N_C, shares, faces) -> bool:
    """Whether ``faces`` are the optimum's active faces: one solve finds it."""
    return warm.from_faces(p, p_WC, f_P, N_C, [s.share for s in shares], faces) is not None


@pytest.mark.parametrize("seed", range(3))
def test_any_faces_given_give_the_cold_forces(seed: int) -> None:
    """Given the right faces (one solve), no faces, every face or random ones
    (the full solution), the forces are the cold solution's."""
    rng = np.random.default_rng(seed)
    for _ in range(30):
        p, pyr, p_WC, w, c_t, shares, target = problem(rng)
        reference = cold(p, pyr, p_WC, w, c_t, shares, target)
        assert reference.status is WrenchStatus.EXACT
        warm = WarmWrench(pyr, w, c_t, shares)
        scale = np.linalg.norm(target[:3])
        right = reference.active_faces
        for faces in (right, np.zeros_like(right), np.ones_like(right),
                      rng.random(right.shape) < 0.2, None):
            result, worst = warm.allocate(p, p_WC, target[:3], target[3:], [shares[0].share],
                                          faces)
            assert result.status is WrenchStatus.EXACT
            assert np.abs(result.f_S - reference.f_S).max() <= AGREE * scale
            want = least_norm_normal_gaf(p, pyr.n_W, p_WC, target[:3], target[3:], w, None)
            assert abs(worst - want) <= AGREE * scale


def test_a_slowly_moving_request_is_solved_from_the_last_faces() -> None:
    """Along a path of requests, each started from the last one's faces: the
    one-solve path holds at nearly every step, with the cold forces."""
    rng = np.random.default_rng(7)
    p, pyr, p_WC, w, c_t, shares, target = problem(rng)
    warm = WarmWrench(pyr, w, c_t, shares)
    scale = np.linalg.norm(target[:3])
    faces, held = None, 0
    steps = 200
    for step in range(steps):
        request = target * (1.0 + 0.02 * np.sin(0.05 * step))
        request[:2] += 0.01 * scale * np.cos(0.03 * step)
        reference = cold(p, pyr, p_WC, w, c_t, shares, request)
        if reference.status is not WrenchStatus.EXACT:
            continue
        held += faces is not None and solved_from(warm, p, p_WC, request[:3], request[3:],
                                                  shares, faces)
        result, _ = warm.allocate(p, p_WC, request[:3], request[3:], [shares[0].share], faces)
        assert np.abs(result.f_S - reference.f_S).max() <= AGREE * scale
        faces = result.active_faces
    assert held >= 0.9 * steps


def test_the_allocator_keeps_its_faces_in_the_context() -> None:
    """The stage with a period: its Context's active faces (its hold's state)
    are the last tick's (they certify that tick's optimum alone, in one
    solve), and each tick's forces are the stateless stage's."""
    rng = np.random.default_rng(11)
    p, pyr, p_WC, w, c_t, shares, target = problem(rng)
    k = len(p)
    ground = np.zeros(k, dtype=bool)
    args = (k, "feasible", 0.8)
    kwargs = dict(weights=w, pyramids=pyr, ground=ground, shares=shares, tangential_weights=c_t)
    stateful, stateless = Allocator(*args, **kwargs, period=1e-3), Allocator(*args, **kwargs)
    law = stateful.law
    warm = WarmWrench(pyr, w, c_t, shares)
    ctx, ctx0 = stateful.CreateDefaultContext(), stateless.CreateDefaultContext()
    hold = stateful.GetSubsystemByName("allocator_law_last_active_faces")
    hold_ctx = stateful.GetMutableSubsystemContext(hold, ctx)
    assert law.HasInputPort("last_active_faces") and not stateless.law.HasInputPort(
        "last_active_faces")
    assert ctx.num_discrete_state_groups() == 1 and ctx0.num_discrete_state_groups() == 0
    for tick in range(5):
        f_P = target[:3] * (1.0 + 0.01 * tick)
        # f_P through r_P: the part of the producible moment across f_P.
        r_P = p_WC + np.cross(f_P, target[3:]) / (f_P @ f_P)
        for system, context in ((stateful, ctx), (stateless, ctx0)):
            for port, value in (("desired_gaf", f_P), ("desired_cop", r_P),
                                ("contact_positions", p.reshape(-1)),
                                ("active_contacts", np.ones(k)), ("com_position", p_WC)):
                system.GetInputPort(port).FixValue(context, value)
        ctx.SetTime(tick * 1e-3)
        f_S = stateful.get_contact_forces_output_port().Eval(ctx)
        want = stateless.get_contact_forces_output_port().Eval(ctx0)
        scale = np.linalg.norm(f_P)
        assert np.abs(f_S - want).max() <= AGREE * scale
        status = stateful.get_allocation_status_output_port().Eval(ctx)
        status0 = stateless.get_allocation_status_output_port().Eval(ctx0)
        assert status[0] == status0[0]  # the kind; the least-norm and commanded normal GAFs:
        assert np.abs(status[1:] - status0[1:]).max() <= AGREE * scale
        hold_ctx.SetDiscreteState(hold.EvalUniquePeriodicDiscreteUpdate(hold_ctx))
        faces = hold_ctx.get_discrete_state(0).value().reshape(k, -1)[:, :warm.faces] > 0.5
        assert solved_from(warm, p, p_WC, f_P, np.cross(r_P - p_WC, f_P), shares, faces)


def test_many_face_sets_on_one_warm_wrench_give_the_cold_forces() -> None:
    """More face sets than a WarmWrench keeps the rows of: each tried once,
    then again, the forces and the least-norm figure are the cold ones."""
    rng = np.random.default_rng(3)
    p, pyr, p_WC, w, c_t, shares, target = problem(rng)
    reference = cold(p, pyr, p_WC, w, c_t, shares, target)
    want = least_norm_normal_gaf(p, pyr.n_W, p_WC, target[:3], target[3:], w, None)
    warm = WarmWrench(pyr, w, c_t, shares)
    scale = np.linalg.norm(target[:3])
    sets = [rng.random(reference.active_faces.shape) < 0.1 for _ in range(40)]
    for faces in [*sets, reference.active_faces, *sets[::-1]]:
        result, worst = warm.allocate(p, p_WC, target[:3], target[3:], [shares[0].share], faces)
        assert np.abs(result.f_S - reference.f_S).max() <= AGREE * scale
        assert abs(worst - want) <= AGREE * scale


def test_points_on_a_line_take_the_cold_figures() -> None:
    """Collinear points (the wrench rows dependent): from any faces given,
    the cold forces, and the least-norm figure where the rows produce the
    request, else None (the caller's least squares then)."""
    pyr = pyramids_from_normals(np.tile([0.0, 0.0, 1.0], (6, 1)), 0.8)
    p = np.column_stack([np.linspace(-0.2, 0.3, 6), np.zeros(6), np.zeros(6)])
    p_WC = np.array([0.05, 0.0, 0.9])
    f_P = np.array([0.0, 0.0, 900.0])
    warm = WarmWrench(pyr)
    for N_C, producible in ((np.zeros(3), True), (np.array([50.0, 20.0, 0.0]), False)):
        reference = whole_wrench_allocation(p, pyr, p_WC, f_P, N_C)
        want = least_norm_normal_gaf(p, pyr.n_W, p_WC, f_P, N_C, None, None)
        for faces in (None, reference.active_faces, np.ones_like(reference.active_faces)):
            result, worst = warm.allocate(p, p_WC, f_P, N_C, [], faces)
            assert np.abs(result.f_S - reference.f_S).max() <= AGREE * 900.0
            assert (worst is not None) == producible
            assert worst is None or abs(worst - want) <= AGREE * 900.0
