"""The named experiments of Section V, one definition each."""
from __future__ import annotations

from dataclasses import dataclass, field, replace

from rig_controllers.interface import Hosted

from aofc_controller.params import ControllerParams
from pendulum_sim.actuator import ActuatorParams
from pendulum_sim.encoder import EncoderParams
from pendulum_sim.plant import PendulumParams
from reference_gen.reference import ReferenceParams
from rig_controllers import registry

DEFAULT_DURATION = 20.0
"""[s] of every scenario unless asked otherwise: four periods of the 0.2 Hz square wave."""
LARGE_AMPLITUDE = 3.0
"""[rad], the command of Fig. 14 that drives the actuator into saturation."""

# Beyond the paper: the nonlinearities its introduction claims the scheme handles. Each level
# is chosen to be of the size of the paper's own dead zone, i.e. clearly felt by the baseline
# but within what a lab amplifier shows.
BACKLASH = 0.1
"""[V], half-width of the play: a band of 0.2 V, the width of the paper's dead zone."""
HYSTERESIS = 0.2
"""[V], largest play threshold of the Prandtl–Ishlinskii loop: a loop 0.2 V wide at most."""
RATE_LIMIT = 10.0
"""[V/s], slew limit: 0 → u_lim takes 0.12 s, comparable to the 0.33 s time constant of C(s)'s
dominant mode (ω_n = 3 rad/s), so the square-wave edges are visibly slowed."""
SENSOR_NOISE = 1e-3
"""[rad], encoder noise standard deviation (about 2.5 counts of the 16000-count encoder),
added to the quantization: the sensor noise w of Fig. 2."""


CHANGEABLE = ("controller", "reference")
"""The parameter sets of a scenario that may change during a run (Change): the loop's own; the
plant's and the amplifier's are the hardware's."""


@dataclass(frozen=True)
class Change:
    """A parameter change during a run: field ``name`` of the scenario's parameter set ``part``
    (one of CHANGEABLE) becomes ``value`` from the first sample stamped at or after ``at_s`` [s],
    in a headless run as in lockstep (`rig sim --set-at`)."""

    at_s: float
    part: str
    name: str
    value: object

    @property
    def at_ns(self) -> int:
        return round(self.at_s * 1e9)


def changed(params, changes) -> object:
    """``params`` (a parameter set) with ``changes`` (Changes of it) applied in order; ValueError
    or TypeError from the dataclass for a value it refuses."""
    for change in changes:
        params = replace(params, **{change.name: change.value})
    return params


@dataclass(frozen=True)
class Scenario:
    """One closed-loop experiment.

    nominal: True runs the plant model (36) as the plant with g(u) = u (the "nominal
        closed loop" of Fig. 11a); the pendulum, actuator and encoder fields are then unused.
    """

    name: str
    description: str
    controller: ControllerParams = field(default_factory=ControllerParams)
    reference: ReferenceParams = field(default_factory=ReferenceParams)
    plant: PendulumParams = field(default_factory=PendulumParams)
    actuator: ActuatorParams = field(default_factory=ActuatorParams)
    encoder: EncoderParams = field(default_factory=EncoderParams)
    nominal: bool = False
    duration: float = DEFAULT_DURATION
    changes: tuple[Change, ...] = ()
    """Parameter changes during the run, in the order of their times."""
    hosted: Hosted | None = None
    """A controller other than the paper's, run instead of it (:func:`with_controller`); ``controller``
    then gives the period and the model (36) that Φ of (37) is measured against."""

    def nominal_counterpart(self) -> "Scenario":
        """The nominal loop (36) + C(s) under the same reference, for ``rms_vs_nominal``."""
        return replace(SCENARIOS["nominal"], reference=self.reference, duration=self.duration,
                       controller=replace(self.controller, use_dc=False, use_nn=False),
                       changes=tuple(c for c in self.changes if c.part == "reference"))


_BASELINE = ControllerParams(use_dc=False, use_nn=False)
_LARGE = ReferenceParams(amplitude=LARGE_AMPLITUDE)


def _with_and_without(name: str, what: str, **fields) -> tuple[Scenario, Scenario]:
    """The proposed scheme as ``name`` and C(s) alone as ``name_baseline``, on the same rig."""
    return (Scenario(name, f"proposed scheme, {what}", **fields),
            Scenario(f"{name}_baseline", f"C(s) alone, {what}", controller=_BASELINE, **fields))


PAPER = ("nominal", "baseline", "proposed", "no_nn", "no_dc", "large_ch", "large_no_ch")
"""The scenarios of Section V (Figs. 11-14)."""

SCENARIOS: dict[str, Scenario] = {s.name: s for s in (
    Scenario("nominal", "plant model (36) with C(s), linear actuator (Fig. 11a, nominal)",
             controller=_BASELINE, nominal=True),
    Scenario("baseline", "the rig with C(s) alone (Fig. 11a)", controller=_BASELINE),
    Scenario("proposed", "u = u_lc + u_dc - u_nn with hedging (Fig. 11b, 12)"),
    Scenario("no_nn", "without u_nn (Fig. 13a)", controller=ControllerParams(use_nn=False)),
    Scenario("no_dc", "without u_dc (Fig. 13b)", controller=ControllerParams(use_dc=False)),
    Scenario("large_ch", "3 rad with control hedging (Fig. 14b, d, f)", reference=_LARGE),
    Scenario("large_no_ch", "3 rad without control hedging (Fig. 14a, c, e)", reference=_LARGE,
             controller=ControllerParams(use_hedge=False)),
    *_with_and_without("backlash", f"backlash of {BACKLASH:g} V before the dead zone",
                       actuator=ActuatorParams(backlash=BACKLASH)),
    *_with_and_without("hysteresis", f"Prandtl-Ishlinskii hysteresis up to {HYSTERESIS:g} V before the dead zone",
                       actuator=ActuatorParams(hysteresis=HYSTERESIS)),
    *_with_and_without("rate_limit", f"amplifier slew limit {RATE_LIMIT:g} V/s",
                       actuator=ActuatorParams(rate_limit=RATE_LIMIT)),
    *_with_and_without("sensor_noise", f"encoder quantization plus {SENSOR_NOISE:g} rad noise",
                       encoder=EncoderParams(quantize=True, noise_std=SENSOR_NOISE)),
)}


def with_controller(scenario: Scenario, name: str) -> Scenario:
    """``scenario`` run by controller ``name`` (a registered name or module:Class) with its default
    parameters at the scenario's period: the paper's (registry.PAPER) leaves the scenario as it is, and
    so does any for the nominal scenario;
    ValueError naming what is wrong (an unknown name, parameters the design refuses)."""
    if name == registry.PAPER or scenario.nominal:  # the nominal loop is the paper's model with C(s): no rig
        return scenario
    cls = registry.find(name)
    params = replace(cls.Params(), dt=scenario.controller.dt)
    registry.make(name, params)
    return replace(scenario, hosted=Hosted(name, params))


def get(name: str) -> Scenario:
    """The scenario of that name; ValueError naming the choices otherwise."""
    try:
        return SCENARIOS[name]
    except KeyError:
        raise ValueError(f"unknown scenario {name!r}; choose one of: {', '.join(SCENARIOS)}") from None
