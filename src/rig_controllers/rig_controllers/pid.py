"""A PID with anti-windup and a dead-zone inverse: the engineer's usual fix for the rig's amplifier,
a baseline beside the paper's adaptive controller (docs/controllers.md, "pid").

Order within a sample k (inputs y[k], y_d[k]); e = y_d − y:
  u_p = K_p e
  u_d = −K_d p_f (y − y_f)            derivative of y (not of e: no kick at a reference edge), through
                                       the low-pass p_f/(s + p_f) whose state is y_f
  v   = u_p + u_i + u_d, clipped to ±u_lim_hat: the voltage the motor is to get
  u   = v + sign(v) u_d_hat           the dead-zone inverse, blended linearly to 0 within ±blend
then u_i += K_i dt e unless v was clipped and e drives it further out (conditional integration:
the anti-windup), and y_f advances by its ZOH discretization.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

from rig_common.schema import param, parameter_set

from .interface import HostedController, Output


@dataclass(frozen=True)
@parameter_set
class PidParams:
    """The PID's gains, placed for the plant model (36) P_n(s) = K_n/(s (s + c)), K_n = 13.49
    rad/(V s²), c = 0.18 1/s: with u_d = K_d s, the loop's characteristic polynomial is
    s³ + (c + K_n K_d) s² + K_n K_p s + K_n K_i, set to (s² + 2ζω s + ω²)(s + ω/5) with ω = 3 rad/s and
    ζ = 0.8, the paper's own nominal loop (s² + 4.8 s + 9.04 of C(s) with (36)): the same bandwidth,
    a fifth of the antiresonance of (35) at 9.9 rad/s and of the first flexible mode at 16 rad/s,
    which a faster loop would excite; the integral's real pole at ω/5 = 0.6 1/s removes the friction's
    steady-state error within a few seconds of a 2.5-s half-period without adding overshoot of its
    own. Hence K_p = (ω² + 2ζω·ω/5)/K_n = 0.881 V/rad, K_i = ω³/5/K_n = 0.400 V/(rad s), K_d =
    (2ζω + ω/5 − c)/K_n = 0.387 V s/rad (tests/unit/test_pid.py places the poles from these).
    derivative_pole = 30 1/s: ten times the loop's bandwidth, so the filter costs the loop little
    phase there, and below the flexible modes' 16 and 27.7 rad/s, which it halves; it also keeps
    the encoder's 16000-count quantization from reaching u as spikes.
    dead_zone_hat = 0.1 V, u_lim_hat = 1.2 V: Fig. 8's amplifier, as the paper's controller takes it.
    blend = 0.02 V: below this |v| the inverse fades to 0 linearly, so that noise around v = 0 does not
    make u jump by ±2 u_d_hat: a fifth of the dead zone."""

    dt: float = param(0.001, "control period (the rig's 1 kHz)", "s", ge=1e-5, le=1.0, read_only=True)
    kp: float = param(0.881, "proportional gain K_p on e = y_d - y", "V/rad", ge=0.0)
    ki: float = param(0.400, "integral gain K_i", "V/(rad s)", ge=0.0)
    kd: float = param(0.387, "derivative gain K_d, on the measured y", "V s/rad", ge=0.0)
    derivative_pole: float = param(30.0, "pole p_f of the derivative's low-pass p_f/(s + p_f)", "1/s", gt=0.0)
    u_lim_hat: float = param(1.2, "the amplifier's saturation as the PID takes it: v is clipped to it and the "
                             "integral held while clipped (anti-windup)", "V", gt=0.0)
    dead_zone_hat: float = param(0.1, "the amplifier's dead-zone half-width as the PID's inverse takes it (0: no "
                                 "inverse)", "V", ge=0.0)
    blend: float = param(0.02, "half-width around v = 0 within which the dead-zone inverse fades to 0", "V", gt=0.0)


class PidState(NamedTuple):
    u_i: float
    """The integral's output [V]."""
    y_f: float
    """The derivative's low-pass state [rad]."""


def dead_zone_inverse(v: float, dead_zone: float, blend: float) -> float:
    """u such that the amplifier's dead zone d passes v: v + sign(v) d, and (1 + d/blend) v within
    ±blend (continuous at ±blend)."""
    if abs(v) >= blend:
        return v + math.copysign(dead_zone, v)
    return v * (1.0 + dead_zone / blend)


class Pid(HostedController):
    """:class:`PidParams`; its internals are the three terms, the motor voltage v wanted and the
    integral's state."""

    Params = PidParams
    INTERNALS = ("u_p", "u_i", "u_d", "v")

    def __init__(self, params: PidParams) -> None:
        super().__init__(params)
        if not params.u_lim_hat > params.dead_zone_hat:
            raise ValueError(f"PidParams: u_lim_hat ({params.u_lim_hat:g} V) must exceed dead_zone_hat "
                             f"({params.dead_zone_hat:g} V)")
        self._lowpass = math.exp(-params.derivative_pole * params.dt)
        """y_f[k+1] = a y_f[k] + (1 − a) y[k]: the ZOH discretization of p_f/(s + p_f)."""

    def initial_state(self) -> PidState:
        return PidState(0.0, 0.0)

    def output(self, state: PidState, y: float, y_d: float) -> tuple[Output, tuple[float, float, bool]]:
        p = self.params
        e = y_d - y
        u_p = p.kp * e
        u_d = -p.kd * p.derivative_pole * (y - state.y_f)
        wanted = u_p + state.u_i + u_d
        v = max(-p.u_lim_hat, min(p.u_lim_hat, wanted))
        u = dead_zone_inverse(v, p.dead_zone_hat, p.blend) if p.dead_zone_hat else v
        winding = v != wanted and e * wanted > 0.0
        return Output(u, (u_p, state.u_i, u_d, v)), (e, y, winding)

    def advance(self, state: PidState, out: Output, update: tuple[float, float, bool]) -> PidState:
        e, y, winding = update
        u_i = state.u_i if winding else state.u_i + self.params.ki * self.params.dt * e
        return PidState(u_i, self._lowpass * state.y_f + (1.0 - self._lowpass) * y)
