"""The controller interface (rig_controllers.interface), finding controllers by name, the PID's
design against the physics of the plant model (36) and the amplifier of Fig. 8, and the paper's
controller and its K(s) loop as hosted controllers (the same numbers as the paper's own loop)."""
import math
from dataclasses import replace

import numpy as np
import pytest
from hosted_examples import TurnsNaN
from rig_controllers.interface import host_advance, host_output
from rig_controllers.pid import Pid, PidParams, dead_zone_inverse

from aofc_controller import controller as ctl
from aofc_controller.hosted import Aofc, Dob, DobParams
from aofc_controller.params import ControllerParams
from aofc_experiments import closed_loop, metrics, scenarios
from pendulum_sim.actuator import dead_zone_saturation
from rig_controllers import registry

SHIPPED = ("aofc", "dob", "pid")


def test_the_shipped_controllers_are_registered_under_the_entry_point_group():
    assert set(SHIPPED) <= set(registry.names())
    assert registry.find("pid") is Pid and registry.find("aofc") is Aofc and registry.find("dob") is Dob
    assert registry.find("rig_controllers.pid:Pid") is Pid


def test_a_wrong_controller_name_is_one_line_naming_the_installed_ones():
    with pytest.raises(registry.UnknownController) as error:
        registry.find("pdi")
    assert "no controller named 'pdi'" in str(error.value) and "pid" in str(error.value)
    assert "\n" not in str(error.value)
    with pytest.raises(registry.UnknownController, match="not a rig_controllers.interface.HostedController"):
        registry.find("math:pi")
    with pytest.raises(registry.UnknownController, match="No module named"):
        registry.find("no_such_module:Thing")


def test_a_design_that_refuses_its_parameters_says_why_in_one_line():
    with pytest.raises(ValueError) as error:
        registry.make("pid", PidParams(u_lim_hat=0.1, dead_zone_hat=0.2))
    assert str(error.value).startswith("controller 'pid' refuses its parameters: PidParams: u_lim_hat")
    with pytest.raises(ValueError, match=r"refuses its parameters: ControllerParams: C\(s\) of \(4\) must be"):
        registry.make("aofc", ControllerParams(c_zero=5.0))


def test_a_non_finite_answer_leaves_the_host_as_0_v_and_the_state_is_held():
    controller = TurnsNaN(PidParams())
    state = controller.initial_state()
    sent = []
    for _ in range(TurnsNaN.NAN_FROM + 2):
        out, update = host_output(controller, state, 0.0, 1.0)
        state = host_advance(controller, state, out, update)
        sent.append((out.u, out.rejected, out.internals))
    assert sent[:TurnsNaN.NAN_FROM] == [(0.5, False, (float(k),)) for k in range(TurnsNaN.NAN_FROM)]
    assert sent[TurnsNaN.NAN_FROM:] == [(0.0, True, (0.0,))] * 2 and state == TurnsNaN.NAN_FROM


def test_pid_gains_place_the_poles_of_the_model_36_loop_where_its_page_says():
    """s(s + c) + K_n (K_d s² + K_p s + K_i)/s: poles at ω = 3 rad/s, ζ = 0.8 and ω/5."""
    p, model = PidParams(), ControllerParams()
    k_n, c = model.model_gain, model.model_pole
    poles = np.sort_complex(np.roots([1.0, c + k_n * p.kd, k_n * p.kp, k_n * p.ki]))
    omega, zeta = 3.0, 0.8
    wanted = np.sort_complex(np.array([-omega / 5, complex(-zeta * omega, omega * math.sqrt(1 - zeta**2)),
                                       complex(-zeta * omega, -omega * math.sqrt(1 - zeta**2))]))
    assert poles == pytest.approx(wanted, abs=2e-3)


@pytest.mark.parametrize("v", [-1.1, -0.5, -0.021, 0.03, 0.4, 1.19])
def test_the_dead_zone_inverse_makes_the_amplifier_apply_v(v):
    p = PidParams()
    u = dead_zone_inverse(v, p.dead_zone_hat, p.blend)
    assert dead_zone_saturation(u, 0.1, 1.2) == pytest.approx(v, abs=1e-15)


def test_the_dead_zone_inverse_is_continuous_at_its_blend():
    p = PidParams()
    for edge in (p.blend, -p.blend):
        inside, outside = (dead_zone_inverse(edge * s, p.dead_zone_hat, p.blend) for s in (1 - 1e-9, 1 + 1e-9))
        assert inside == pytest.approx(outside, abs=1e-8)


def test_pid_terms_and_its_integral_on_a_constant_error():
    p = PidParams(kd=0.0)
    pid = Pid(p)
    state = pid.initial_state()
    for _ in range(100):
        out, update = pid.output(state, 0.2, 0.5)
        state = pid.advance(state, out, update)
    assert out.internals[0] == pytest.approx(p.kp * 0.3)
    assert state.u_i == pytest.approx(100 * p.ki * p.dt * 0.3)


def test_pid_integral_holds_while_the_command_is_clipped_by_its_error_anti_windup():
    pid = Pid(PidParams(kd=0.0))
    state = pid.initial_state()
    for _ in range(1000):  # e = 3 rad: K_p e = 2.6 V, far past u_lim_hat
        out, update = pid.output(state, 0.0, 3.0)
        state = pid.advance(state, out, update)
    assert state.u_i == 0.0 and out.internals[3] == 1.2 and out.u == pytest.approx(1.3)
    out, update = pid.output(state, 3.2, 3.0)  # the error turns: it integrates again
    assert pid.advance(state, out, update).u_i < 0.0


def test_pid_removes_a_constant_input_disturbance_on_the_model_36():
    """The model (36) driven by u − 0.05 V (a friction-like offset), y_d = 0.5 rad: y settles at
    y_d (integral action), which a PD alone would miss by 0.05/K_p."""
    model = ControllerParams()
    p = PidParams(dead_zone_hat=0.0)
    pid = Pid(p)
    a = np.array([[0.0, 1.0], [0.0, -model.model_pole]])
    b = np.array([0.0, model.model_gain])
    x, state, h = np.zeros(2), pid.initial_state(), p.dt
    for _ in range(30_000):
        out, update = pid.output(state, x[0], 0.5)
        state = pid.advance(state, out, update)
        x = x + h * (a @ x + b * (out.u - 0.05))
    assert x[0] == pytest.approx(0.5, abs=1e-4)


def test_the_hosted_paper_controller_steps_exactly_as_the_paper_s_own():
    law = ctl.Controller(ControllerParams())
    hosted = Aofc(ControllerParams())
    s_own, s_hosted = law.initial_state(), hosted.initial_state()
    for k in range(300):
        y, y_d = 0.3 * math.sin(0.01 * k), 1.0
        s_own, own = ctl.step(law, s_own, y, y_d)
        out, update = host_output(hosted, s_hosted, y, y_d)
        s_hosted = host_advance(hosted, s_hosted, out, update)
        assert out.u == own.u and out.internals == (own.u_lc, own.u_dc, own.u_nn, own.y_m, own.e_1, *own.e_hat)
    assert np.array_equal(s_own.M, s_hosted.M) and np.array_equal(s_own.N, s_hosted.N)


def test_the_disturbance_observer_is_the_paper_s_loop_without_the_nn_to_the_last_bit():
    hosted = closed_loop.run(scenarios.with_controller(scenarios.get("proposed"), "dob"), 3.0)
    paper = closed_loop.run(scenarios.get("no_nn"), 3.0)
    for column in ("y", "u", "g_u", "y_m", "u_lc", "u_dc", "phi"):
        assert np.array_equal(hosted[column], paper[column]), column
    assert np.isnan(hosted["u_nn"]).all() and np.isnan(hosted["e_hat1"]).all()
    assert DobParams().paper() == replace(ControllerParams(), use_nn=False)


LACKING = {"aofc": set(), "dob": {"u_nn", "e_hat1", "e_hat2"},
           "pid": {"y_m", "u_lc", "u_dc", "u_nn", "e_hat1", "e_hat2"}}


@pytest.mark.parametrize("name", SHIPPED)
def test_each_shipped_controller_runs_the_rig_headless_and_its_metrics_say_what_it_lacks(name):
    traj = closed_loop.run(scenarios.with_controller(scenarios.get("proposed"), name), 2.0)
    report = metrics.compute(traj, None)
    assert report["finite"] and report["bounded"]
    assert metrics.absent(traj) == LACKING[name]
    for column in LACKING[name]:
        assert np.isnan(traj[column]).all()
    for key, needs in metrics.NEEDS.items():
        if set(needs) & LACKING[name]:
            assert isinstance(report[key], metrics.Undefined) and name in report[key].reason
        else:
            assert math.isfinite(report[key]) or isinstance(report[key], metrics.Undefined), key


def test_a_controller_name_for_a_scenario_is_checked_once():
    with pytest.raises(registry.UnknownController):
        scenarios.with_controller(scenarios.get("proposed"), "nope")
    assert scenarios.with_controller(scenarios.get("baseline"), "aofc") is scenarios.get("baseline")
    assert scenarios.with_controller(scenarios.get("proposed"), "pid").hosted.params == PidParams()


def test_a_hosted_controller_at_another_period_than_the_rigs_is_refused():
    from dataclasses import replace

    from aofc_experiments import closed_loop, scenarios

    s = scenarios.with_controller(scenarios.get("proposed"), "pid")
    s = replace(s, hosted=replace(s.hosted, params=replace(s.hosted.params, dt=0.002)))
    with pytest.raises(ValueError, match="periods differ: 0.001, 0.001, 0.002"):
        closed_loop.run(s, 0.01)
