"""What a controller must provide for the rig to host it (docs/controllers.md), without ROS.

The shape the paper's controller has (aofc_controller.controller): a frozen parameter dataclass
(rig_common.schema, so that a node can declare it), a design made from it once, which may refuse
values (ValueError), an initial state, and per sample :meth:`HostedController.output`, which gives
u at once, then :meth:`HostedController.advance`, which the host calls once u has left (off the
loop's serial path). The state is a value: advance returns the next one.

The rig gives a controller its sample period (its parameters' ``dt``, which must be the loop's),
the measured output y = θ3 [rad] (encoder 3) and the reference y_d [rad] of each sample. What it
gives back: u [V], and its named internals (INTERNALS, published on controller/internals and
kept in the bag under those names).
"""
from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any, ClassVar, NamedTuple


class Output(NamedTuple):
    """One sample's answer."""

    u: float
    """Motor voltage command [V]."""
    internals: tuple[float, ...]
    """The values of the controller's INTERNALS, in that order."""
    rejected: bool = False
    """The controller refused this sample (say, an input that is not finite): the host sends this u
    (the paper's controller holds its last command) and does not advance the state."""


class HostedController(ABC):
    """A controller the rig can host: subclass it, set the class attributes, and register the class
    under the entry-point group ``rig.controllers`` (rig_controllers.registry)."""

    Params: ClassVar[type]
    """Its frozen parameter dataclass (@parameter_set, every field a rig_common.schema.param), with a
    field ``dt`` [s], the sample period."""
    INTERNALS: ClassVar[tuple[str, ...]] = ()
    """Names of the internal signals :meth:`output` gives besides u (not "y_d": the host adds it)."""
    WINDOWED: ClassVar[tuple[str, ...]] = ()
    """Status keys of the values :meth:`windowed` gives: the node's status shows each one's RMS over
    its statistics window."""

    def __init__(self, params: Any) -> None:
        """The design; ValueError naming what is wrong when ``params`` cannot be used."""
        if not isinstance(params, self.Params):
            raise TypeError(f"{type(self).__name__} takes {self.Params.__name__}, got {type(params).__name__}")
        self.params = params

    @abstractmethod
    def initial_state(self) -> Any:
        """The state at the first sample."""

    @abstractmethod
    def output(self, state: Any, y: float, y_d: float) -> tuple[Output, Any]:
        """This sample's answer, and what :meth:`advance` needs besides the state (its own type)."""

    @abstractmethod
    def advance(self, state: Any, out: Output, update: Any) -> Any:
        """The state at the next sample, after the sample whose :meth:`output` was ``out``, ``update``."""

    def windowed(self, state: Any) -> tuple[float, ...]:
        """After each advance: values for WINDOWED (default: none)."""
        return ()

    def status(self, state: Any) -> tuple[list[str], dict[str, str]]:
        """Errors (empty: fine) and values for the node's /diagnostics status, from the state (it runs
        on the node's side thread: read the state, never change it)."""
        return [], {}


def host_output(controller: HostedController, state: Any, y: float, y_d: float) -> tuple[Output, Any]:
    """:meth:`HostedController.output` as every host takes it (the node and the headless loop alike):
    an answer whose u or internals are not finite becomes a rejected one of 0 V (what the amplifier
    applies for a lost command) with 0 internals, so that no NaN leaves the controller."""
    out, update = controller.output(state, y, y_d)
    if math.isfinite(out.u) and all(map(math.isfinite, out.internals)):
        return out, update
    return Output(0.0, (0.0,) * len(controller.INTERNALS), True), None


def host_advance(controller: HostedController, state: Any, out: Output, update: Any) -> Any:
    """:meth:`HostedController.advance`, or the state as it is after a rejected answer."""
    return state if out.rejected else controller.advance(state, out, update)


@dataclass(frozen=True)
class Hosted:
    """A scenario's controller when it is not the paper's own: its registered name (or
    ``module:Class``) and its parameters."""

    name: str
    params: Any
