"""One declaration per parameter, without ROS: a dataclass field carries its description, unit,
bounds and whether it may change at run time (:func:`param`), the way generate_parameter_library
keeps one schema per parameter.

:func:`parameter_set` (below ``@dataclass(frozen=True)``) makes a dataclass of such fields
validate every instance against them (type, finiteness, bounds, choices) before its own
cross-field rules in ``__post_init__``, and appends a line per field to its docstring.
``rig_common.parameters`` declares the same fields as ROS parameters, and ``rig config``
writes the nodes' ``config/*.yaml`` from them.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Callable, TypeVar

KEY = "rig_param"
"""The key of a field's metadata that holds its :class:`Param`."""
T = TypeVar("T")


@dataclass(frozen=True)
class Param:
    """How one field may be set. Bounds are inclusive (``ge``, ``le``) or strict (``gt``, ``lt``);
    ``choices`` lists the values a string may take; ``read_only``: fixed once a node runs
    (physical constants, structure)."""

    description: str
    unit: str = ""
    ge: float | None = None
    gt: float | None = None
    le: float | None = None
    lt: float | None = None
    choices: tuple[str, ...] = ()
    read_only: bool = False

    @property
    def low(self) -> float | None:
        return self.ge if self.gt is None else self.gt

    @property
    def high(self) -> float | None:
        return self.le if self.lt is None else self.lt

    def text(self) -> str:
        """The description with its unit and choices, as ROS tools and the config files show it."""
        unit = f" [{self.unit}]" if self.unit else ""
        choices = f" ({' | '.join(self.choices)})" if self.choices else ""
        return f"{self.description}{unit}{choices}"

    def bounds_text(self) -> str:
        parts = [f"{op} {bound:g}" for op, bound in ((">=", self.ge), (">", self.gt), ("<=", self.le),
                                                      ("<", self.lt)) if bound is not None]
        return " and ".join(parts)

    def rules_text(self) -> str:
        """The bounds and whether it is read-only, as the docstrings, config files and --help show them."""
        return ", ".join(r for r in (self.bounds_text(), "read-only" if self.read_only else "") if r)


def param(default: Any, description: str, unit: str = "", **rules: Any) -> Any:
    """A dataclass field with its :class:`Param` (``rules``: ge, gt, le, lt, choices, read_only)."""
    return dataclasses.field(default=default, metadata={KEY: Param(description, unit, **rules)})


def spec(cls_or_instance: Any, name: str) -> Param:
    """The :class:`Param` of one field."""
    found = {f.name: f for f in dataclasses.fields(cls_or_instance)}[name]
    return found.metadata[KEY]


def fields(cls_or_instance: Any) -> list[tuple[str, Param]]:
    """(name, Param) of every field, in declaration order."""
    return [(f.name, f.metadata[KEY]) for f in dataclasses.fields(cls_or_instance)]


def _kind(value: Any, default: Any) -> str | None:
    """Why ``value`` is not of the field's type (the type of its default), or None."""
    if isinstance(default, bool):
        return None if isinstance(value, bool) else "a boolean"
    if isinstance(default, int):
        return None if isinstance(value, int) and not isinstance(value, bool) else "an integer"
    if isinstance(default, float):
        ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
        return None if ok else "a finite number"
    return None if isinstance(value, type(default)) else f"a {type(default).__name__}"


def check(instance: Any) -> None:
    """ValueError naming the first field whose value breaks its declaration."""
    owner = type(instance).__name__
    for f in dataclasses.fields(instance):
        p: Param = f.metadata[KEY]
        value = getattr(instance, f.name)
        kind = _kind(value, f.default)
        if kind is None and p.choices and value not in p.choices:
            kind = f"one of {p.choices}"
        if kind is None and not isinstance(value, (bool, str)) and not within(value, p):
            kind = f"{_kind_name(f.default)} {p.bounds_text()}"
        if kind is not None:
            raise ValueError(f"{owner}.{f.name} must be {kind}, got {value!r}")


def _kind_name(default: Any) -> str:
    return "an integer" if isinstance(default, int) else "a finite number"


def within(value: float, p: Param) -> bool:
    """Whether ``value`` keeps ``p``'s bounds."""
    return not ((p.ge is not None and value < p.ge) or (p.gt is not None and value <= p.gt)
                or (p.le is not None and value > p.le) or (p.lt is not None and value >= p.lt))


def parameter_set(cls: type[T]) -> type[T]:
    """Below ``@dataclass(frozen=True)``: every field of the class is declared with :func:`param`;
    each instance is checked against the declarations on construction, before the class's own
    ``__post_init__`` (which keeps the cross-field rules), and the docstring lists the fields."""
    if dataclasses.is_dataclass(cls):
        raise TypeError(f"{cls.__name__}: put @parameter_set below @dataclass, so that it runs first")
    declared = {name: cls.__dict__.get(name) for name in cls.__dict__.get("__annotations__", {})}
    missing = [name for name, f in declared.items() if not (isinstance(f, dataclasses.Field) and KEY in f.metadata)]
    if missing:
        raise TypeError(f"{cls.__name__}: declare {missing} with rig_common.schema.param")
    own: Callable[[Any], None] | None = cls.__dict__.get("__post_init__")

    def __post_init__(self) -> None:
        check(self)
        if own is not None:
            own(self)
    cls.__post_init__ = __post_init__  # type: ignore[attr-defined]
    lines = [_field_doc(name, f.default, f.metadata[KEY]) for name, f in declared.items()]
    cls.__doc__ = (cls.__doc__ or "").rstrip() + "\n\n    Parameters (rig_common.schema):\n" + "\n".join(lines) + "\n"
    return cls


def _field_doc(name: str, default: Any, p: Param) -> str:
    rules = p.rules_text()
    return f"    {name} = {default!r}: {p.text()}" + (f"; {rules}" if rules else "")
