"""docs/departures.md §7: the thesis's printed gains are not SI gains. Read
in SI units on the simulated P-R-R they give loops that are unstable or take
minutes to settle; the gains prr-dyn uses settle in milliseconds."""
from __future__ import annotations

import numpy as np

from prr_dyn.control.convex import design, sync_error
from prr_dyn.control.convex.samples import SampleController
from prr_dyn.thesis import ch6_inputs, experiments
from prr_dyn.thesis import prr as prr_module
from prr_dyn.thesis.experiments import TUNED_BANDWIDTH

#: Printed gains. Ch. 4-5 PID (Table 5.1, §4.4.1): K_p = 1.8 "N",
#: K_i = 1.0, K_d = 0.015 "N·s". Ch. 6 PD samples (Table 6.1): K_p = 2.0,
#: 1.8, 3.2 and K_d = 0.016, 0.012, 0.012.
PRINTED_PID = (1.8, 1.0, 0.015)
PRINTED_PD = ((2.0, 0.016), (1.8, 0.012), (3.2, 0.012))

#: A loop "takes minutes" if its slowest mode decays with a time constant
#: above 60 s; an SI loop is "fast" below 50 ms (settled within 0.2 s). The
#: values found are far from both bounds: printed PD 125-167 s, printed PID
#: unstable; tuned PID 4 ms, SI PD samples 21-25 ms.
MINUTES_S, FAST_S = 60.0, 0.05


def slowest_time_constant(poles) -> float:
    """1 / the smallest decay rate of stable poles; inf if one is unstable."""
    rate = -np.max(np.real(poles))
    return np.inf if rate <= 0 else 1.0 / rate


def pid_poles(m, kp, ki, kd, damping=0.0):
    """Poles of m s² + (K_d + b) s + K_p + K_i / s on one slider (SI)."""
    return np.roots([m, kd + damping, kp, ki])


def test_printed_pid_gains_in_si_do_not_control_the_slider(prr):
    """Nominal slider masses diag(H) + armature from the model at neutral
    (14.3 kg reflected motor inertia plus the bracket and links): the printed
    PID gains leave the loop unstable (Routh: K_d K_p < m K_i) even with the
    plant's 8.3 N·s/m damping; the tuned rule (triple pole at −ω) is fast."""
    s = prr.state(prr.neutral[prr.idx_a])
    masses = np.diag(s.H) + prr.drive_armature
    assert np.all(masses > 14.0)                           # the armature dominates
    for m, b in zip(masses, prr.drive_damping, strict=True):
        tau_printed = slowest_time_constant(pid_poles(m, *PRINTED_PID, damping=b))
        assert tau_printed > MINUTES_S, (m, tau_printed)
        w = TUNED_BANDWIDTH["pid"]
        kp, ki, kd = 3 * m * w**2, m * w**3, 3 * m * w      # control/pid.py's rule
        assert slowest_time_constant(pid_poles(m, kp, ki, kd)) < FAST_S


def test_printed_ch6_gains_in_si_take_minutes_to_settle(prr):
    """Ch. 6 PD samples on the feedback-linearized double integrator with the
    coupling I + σS of ch6-step: the printed K_p, K_d give a stable loop whose
    slowest mode has a time constant of minutes (≈ 2/K_d); the SI samples of
    the design settle in milliseconds."""
    geom = prr_module.geometry(prr)
    start, end = experiments.get("ch6-step").vertices[[0, -1]]
    S = sync_error.synchronization_matrix(ch6_inputs.joint_travel(geom, start, end))
    coupling = sync_error.coupling_matrix(S, sync_error.SIGMA_THESIS)
    for k, (kp, kd) in enumerate(PRINTED_PD):
        poles = SampleController(f"printed H{k + 1}", kp, kd, coupling).closed_loop().poles()
        tau = slowest_time_constant(poles)
        assert MINUTES_S < tau < np.inf, (kp, kd, tau)
    si = sync_error.coupling_matrix(S, design.DEFAULT_SIGMA)
    for s in design.make_samples(si):
        assert slowest_time_constant(s.closed_loop().poles()) < FAST_S, s.name
