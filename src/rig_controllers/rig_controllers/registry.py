"""Controllers found by name: the entry points of the group ``rig.controllers`` that installed
packages declare (``pid = rig_controllers.pid:Pid``), or a ``module:Class`` given as the name."""
from __future__ import annotations

import functools
import importlib
from importlib.metadata import EntryPoint, entry_points

from .interface import HostedController

GROUP = "rig.controllers"
PAPER = "aofc"
"""The name of the paper's controller: a scenario with it runs the paper's own loop."""


class UnknownController(ValueError):
    """A controller name that names no installed controller (one line, with the installed ones)."""


@functools.cache
def _registered() -> dict[str, EntryPoint]:
    """The group's entry points by name, read once per process (a scan of every installed
    distribution: 10-60 ms here, which each node's start would otherwise pay several times)."""
    found: dict[str, EntryPoint] = {}
    for ep in entry_points(group=GROUP):
        found.setdefault(ep.name, ep)
    return found


def names() -> list[str]:
    """The names registered in the group, sorted."""
    return sorted(_registered())


def find(name: str) -> type[HostedController]:
    """The controller class of a registered ``name`` or of ``module:Class``; UnknownController
    naming what is wrong."""
    if ":" in name:
        module, _, attribute = name.partition(":")
        try:
            found = getattr(importlib.import_module(module), attribute)
        except (ImportError, AttributeError) as error:
            raise UnknownController(f"controller {name!r}: {error}") from None
    else:
        if name not in _registered():
            raise UnknownController(f"no controller named {name!r}; installed: {', '.join(names()) or 'none'} "
                                    f"(or give module:Class)")
        found = _registered()[name].load()
    if not (isinstance(found, type) and issubclass(found, HostedController)):
        raise UnknownController(f"controller {name!r} is not a rig_controllers.interface.HostedController")
    return found


def make(name: str, params=None) -> HostedController:
    """The design of controller ``name`` for ``params`` (default: its Params' defaults); ValueError
    naming what is wrong (an unknown name, parameters its design refuses)."""
    cls = find(name)
    try:
        return cls(cls.Params() if params is None else params)
    except (ValueError, TypeError) as error:
        raise ValueError(f"controller {name!r} refuses its parameters: {error}") from None
