"""One declaration per parameter (rig_common.schema): the checks, the ROS descriptors and the
docstrings all come from it."""
import math
from dataclasses import dataclass

import pytest

from aofc_controller.params import ControllerParams
from pendulum_sim.actuator import ActuatorParams
from rig_common import schema
from rig_common.schema import param, parameter_set


@dataclass(frozen=True)
@parameter_set
class Example:
    """An example."""

    gain: float = param(1.0, "a gain", "V/rad", gt=0.0, le=10.0)
    count: int = param(3, "a count", ge=1, read_only=True)
    shape: str = param("a", "a shape", choices=("a", "b"))
    on: bool = param(True, "a switch")

    def __post_init__(self) -> None:
        if self.count > 5 and self.gain > 5.0:
            raise ValueError("Example: count > 5 needs gain <= 5")


@pytest.mark.parametrize("kwargs, words", [
    ({"gain": 0.0}, "Example.gain must be a finite number > 0 and <= 10, got 0.0"),
    ({"gain": 10.5}, "<= 10"),
    ({"gain": math.nan}, "Example.gain must be a finite number"),
    ({"gain": True}, "Example.gain must be a finite number"),  # a bool is not a number here
    ({"count": 0}, "Example.count must be an integer >= 1, got 0"),
    ({"count": 2.0}, "Example.count must be an integer"),
    ({"shape": "c"}, "Example.shape must be one of"),
    ({"on": 1}, "Example.on must be a boolean"),
    ({"count": 6, "gain": 6.0}, "count > 5 needs gain <= 5"),  # the class's own rule, after the fields'
])
def test_each_declaration_is_checked_on_construction(kwargs, words):
    with pytest.raises(ValueError, match=words.replace("(", r"\(").replace(")", r"\)")):
        Example(**kwargs)


def test_good_values_and_integers_for_floats_pass():
    assert Example(gain=2, count=6, shape="b", on=False).gain == 2


def test_the_declaration_reaches_the_docstring_and_the_ros_descriptor():
    from rig_common.parameters import descriptor

    assert "gain = 1.0: a gain [V/rad]; > 0 and <= 10" in Example.__doc__
    assert "count = 3: a count; >= 1, read-only" in Example.__doc__
    d = descriptor("gain", 1.0, schema.spec(Example, "gain"))
    assert d.description == "a gain [V/rad]" and not d.read_only
    assert (d.floating_point_range[0].from_value, d.floating_point_range[0].to_value) == (0.0, 10.0)
    c = descriptor("count", 3, schema.spec(Example, "count"))
    assert c.read_only and c.integer_range[0].from_value == 1


def test_a_field_without_a_declaration_or_the_wrong_decorator_order_is_refused():
    with pytest.raises(TypeError, match="declare"):
        @dataclass(frozen=True)
        @parameter_set
        class Undeclared:
            x: float = 1.0
    with pytest.raises(TypeError, match="below @dataclass"):
        @parameter_set
        @dataclass(frozen=True)
        class Reversed:
            x: float = param(1.0, "x")


def test_every_core_parameter_is_declared_with_a_description():
    for cls in (ControllerParams, ActuatorParams):
        for name, spec in schema.fields(cls):
            assert spec.description, name
    assert schema.spec(ControllerParams, "observer_pole_re").lt == 0.0
