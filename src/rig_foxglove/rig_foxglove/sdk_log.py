"""The Foxglove SDK's own log lines (a client's malformed message, an unknown channel, a client
that connects or goes) on the bridge's ROS log, one line per kind of event at most every
THROTTLE_S, with the count of the like ones left out meanwhile: a client that sends garbage in a
loop costs a line a second, not a line a message."""
from __future__ import annotations

import logging
import re
import time

import foxglove

SDK_LOGGER = "foxglove"
THROTTLE_S = 1.0
_VARIABLE = re.compile(r"\d+(?:[.:]\d+)*")
"""Addresses, ports, ids and positions: what differs between two lines of one kind."""
_BROKEN = re.compile(r"Error (?:sending message to|receiving from) client (\S+:\d+):")
"""The SDK's lines when a client's connection breaks (one for the read side, one per write that
fails): one event, the connection lost, of that client."""


def kind(message: str) -> str:
    """What two log lines of one kind of event have in common."""
    broken = _BROKEN.search(message)
    return f"connection lost: {broken.group(1)}" if broken else _VARIABLE.sub("#", message)


class ThrottledForward(logging.Handler):
    """Passes SDK records to ``logger`` (an rclpy logger) at their level, throttled per kind."""

    def __init__(self, logger, clock=time.monotonic) -> None:
        super().__init__()
        self._logger, self._clock = logger, clock
        self._last: dict[str, float] = {}
        self._held: dict[str, int] = {}

    def emit(self, record: logging.LogRecord) -> None:
        message = record.getMessage()
        key = f"{record.levelno}:{kind(message)}"
        now = self._clock()
        if now - self._last.get(key, -THROTTLE_S) < THROTTLE_S:
            self._held[key] = self._held.get(key, 0) + 1
            return
        self._last[key] = now
        held = self._held.pop(key, 0)
        text = f"foxglove: {message}" + (f" (and {held} more like it)" if held else "")
        if record.levelno >= logging.ERROR:
            self._logger.error(text)
        elif record.levelno >= logging.WARNING:
            self._logger.warning(text)
        else:
            self._logger.info(text)


def forward_to(logger) -> ThrottledForward:
    """Send the SDK's records of INFO and above to ``logger`` (and nowhere else)."""
    handler = ThrottledForward(logger)
    sdk = logging.getLogger(SDK_LOGGER)
    sdk.addHandler(handler)
    sdk.setLevel(logging.INFO)
    sdk.propagate = False
    foxglove.set_log_level(logging.INFO)
    return handler
