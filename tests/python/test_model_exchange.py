"""TwoLinkArm.fmu as a Model Exchange FMU in fmpy, FMI 2.0 and FMI 3.0: its validator, and
fmpy's CVode integrating the arm's derivatives against the Co-Simulation FMU (which
integrates the same right-hand side with its own Runge-Kutta method) and against an
integration written here from the paper's equations, independently of the Rust code."""

import math

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.validation import validate_fmu

from conftest import fmu_path

PACKAGES = ("TwoLinkArm.fmu", "fmi3/TwoLinkArm.fmu")
STATES = ("q1", "q2", "dq1", "dq2")
# A constant torque, so that the inputs are exactly known to the reference below.
TAU = (30.0, 5.0)
STOP = 2.0
INTERVAL = 0.01


def arm_rhs(t, x, tau=TAU, m1=4.0, m2=2.0, l1=1.0, l2=0.8, g=9.8, a=(10.0, 10.0), w=1.0):
    """Eq. (17)-(18) with point masses at the link ends, the built-in disturbance
    a_i sin(w t) added to the torque: M(q) ddq = tau + tau_d - C(q, dq) dq - G(q)."""
    q1, q2, dq1, dq2 = x
    v, q01, q02 = (m1 + m2) * l1**2, m2 * l2**2, m2 * l1 * l2
    q03, q04 = (m1 + m2) * l1, m2 * l2
    c2, s2 = math.cos(q2), math.sin(q2)
    m11, m12, m22 = v + q01 + 2 * q02 * c2, q01 + q02 * c2, q01
    h = q02 * s2
    # C dq for C = [[-h dq2, -h (dq1 + dq2)], [h dq1, 0]].
    cdq1 = -h * dq2 * dq1 - h * (dq1 + dq2) * dq2
    cdq2 = h * dq1 * dq1
    g1 = q03 * g * math.cos(q1) + q04 * g * math.cos(q1 + q2)
    g2 = q04 * g * math.cos(q1 + q2)
    d = math.sin(w * t)
    b1 = tau[0] + a[0] * d - cdq1 - g1
    b2 = tau[1] + a[1] * d - cdq2 - g2
    det = m11 * m22 - m12 * m12
    return (dq1, dq2, (m22 * b1 - m12 * b2) / det, (m11 * b2 - m12 * b1) / det)


def rk4(times, x0, h):
    """Classical Runge-Kutta with steps of h (a divisor of the interval), the state at
    each of `times`."""
    per = round(INTERVAL / h)
    x, t, out = tuple(x0), 0.0, [tuple(x0)]
    for k in range(1, len(times)):
        for j in range(per):
            t = times[k - 1] + j * h
            k1 = arm_rhs(t, x)
            k2 = arm_rhs(t + h / 2, [xi + h / 2 * ki for xi, ki in zip(x, k1)])
            k3 = arm_rhs(t + h / 2, [xi + h / 2 * ki for xi, ki in zip(x, k2)])
            k4 = arm_rhs(t + h, [xi + h * ki for xi, ki in zip(x, k3)])
            x = tuple(xi + h / 6 * (a + 2 * b + 2 * c + d)
                      for xi, a, b, c, d in zip(x, k1, k2, k3, k4))
        out.append(x)
    return np.array(out)


@pytest.fixture(params=PACKAGES)
def plant(request):
    return fmu_path(request.param)


def test_validator_reports_no_problems_and_sees_the_states(plant):
    assert validate_fmu(str(plant)) == []
    md = read_model_description(str(plant), validate=True)
    assert md.modelExchange.modelIdentifier == md.coSimulation.modelIdentifier == "TwoLinkArm"
    # The states in the order of the derivatives, each derivative naming its state.
    assert [d.variable.derivative.name for d in md.derivatives] == list(STATES)
    assert [d.variable.name for d in md.derivatives] == [f"der({s})" for s in STATES]
    assert md.numberOfEventIndicators in (0, None)


def simulate(plant, fmi_type, **kw):
    return simulate_fmu(
        str(plant),
        fmi_type=fmi_type,
        stop_time=STOP,
        output_interval=INTERVAL,
        start_values={"tau1": TAU[0], "tau2": TAU[1]},
        output=list(STATES),
        **kw,
    )


def test_cvode_agrees_with_co_simulation_and_an_independent_integration(plant):
    me = simulate(plant, "ModelExchange", solver="CVode", relative_tolerance=1e-10)
    loose = simulate(plant, "ModelExchange", solver="CVode", relative_tolerance=1e-7)
    cs = simulate(plant, "CoSimulation")
    assert len(me) == len(cs) == round(STOP / INTERVAL) + 1
    assert np.array_equal(me["time"], cs["time"])

    # The reference: RK4 at 0.5 ms, with its own error estimated from a run at 1 ms (fourth
    # order: the error of the finer run is about a fifteenth of their difference).
    x0 = (0.5, -0.5, 0.3, 0.5)
    fine = rk4(me["time"], x0, 5e-4)
    coarse = rk4(me["time"], x0, 1e-3)
    reference_error = np.max(np.abs(fine - coarse)) / 15
    assert reference_error < 1e-10, reference_error

    for i, name in enumerate(STATES):
        # The Co-Simulation FMU: sixth order in steps of at most 2 ms, ~1e-11 from the exact
        # solution over seconds (plant-fmu's own accuracy tests); 1e-9 leaves room.
        cs_error = np.max(np.abs(cs[name] - fine[:, i]))
        assert cs_error < 1e-9, (name, cs_error)
        # CVode with rtol = 1e-10 (and fmpy's atol = rtol times the nominals, which are 1)
        # bounds each step's local error; over 2 s the global error is at most about their
        # sum, rtol times the steps CVode takes (of the order of 10^3 at this tolerance):
        # 1e-7. A wrong right-hand side (the 10 N.m disturbance missing, say) is off by ~0.1.
        for other, what in ((cs[name], "co-simulation"), (fine[:, i], "reference")):
            error = np.max(np.abs(me[name] - other))
            assert error < 1e-7, (name, what, error)
        # And the agreement is CVode's, following its tolerance: 1000 times looser, at
        # least 100 times further from the reference.
        loose_error = np.max(np.abs(loose[name] - fine[:, i]))
        tight_error = np.max(np.abs(me[name] - fine[:, i]))
        assert loose_error > 100 * tight_error, (name, loose_error, tight_error)
    # The run went somewhere: the torque moved the arm far from its start.
    assert abs(me["q1"][-1] - x0[0]) > 1.0


def test_the_disturbance_is_in_the_derivatives(plant):
    # Without the built-in disturbance the arm ends elsewhere: the ME derivatives depend on
    # time through it, as the Co-Simulation step does.
    with_it = simulate(plant, "ModelExchange", solver="CVode", relative_tolerance=1e-8)
    without = simulate_fmu(
        str(plant),
        fmi_type="ModelExchange",
        solver="CVode",
        relative_tolerance=1e-8,
        stop_time=STOP,
        output_interval=INTERVAL,
        start_values={"tau1": TAU[0], "tau2": TAU[1], "dist_a1": 0.0, "dist_a2": 0.0},
        output=list(STATES),
    )
    assert abs(with_it["q1"][-1] - without["q1"][-1]) > 0.05
