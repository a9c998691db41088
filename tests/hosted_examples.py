"""Controllers for the tests of hosting (found as ``hosted_examples:Class``, tests/ being on the path)."""
import math

from rig_controllers.interface import HostedController, Output
from rig_controllers.pid import PidParams


class TurnsNaN(HostedController):
    """A PID's parameters, a constant 0.5 V, and from its 200th sample on a NaN answer."""

    Params = PidParams
    INTERNALS = ("k",)
    NAN_FROM = 200

    def initial_state(self) -> int:
        return 0

    def output(self, state: int, y: float, y_d: float):
        return Output(math.nan if state >= self.NAN_FROM else 0.5, (float(state),)), None

    def advance(self, state: int, out: Output, update) -> int:
        return state + 1
