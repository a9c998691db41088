"""A node's parameter events and log lines, sent with the interpreter's lock released.

rclpy keeps the interpreter's lock through the whole of a publish, its conversion of the message from
Python objects and the DDS send alike (rclpy/src/rclpy/publisher.cpp: no release in ``publish`` or
``publish_raw``), and the loop's thread of the same process waits for that lock meanwhile. A call into a C
library through ctypes releases it for the call's length, so here the loop waits for the Python part only: a
parameter event is encoded in Python (:func:`rig_common.cdr.encode_parameter_event`, which the switch
interval cuts) and handed to rcl's ``rcl_publish_serialized_message``, the function rclpy's
``publish_raw`` calls. (The loop's own publishes keep rclpy's: a loop thread that let the lock go
during its send would then wait for it back.) A log line likewise goes to rcutils' ``rcutils_log``, the
function rclpy's logger calls (rclpy/src/rclpy/logging.cpp, the lock held through it), which writes the
console line and sends it to /rosout. Measured: docs/performance.md, "Tuning a running rig after the fix".
"""
from __future__ import annotations

import ctypes
import sys

from rclpy.impl.implementation_singleton import rclpy_implementation  # noqa: F401 (loads rcl and rcutils)

from . import cdr

_RCL = ctypes.CDLL("librcl.so")
"""rcl's and rcutils' shared libraries: the copies rclpy's extension loaded, which the loader returns by name."""
_RCUTILS = ctypes.CDLL("librcutils.so")
SEVERITY = {"debug": 10, "info": 20, "warning": 30, "error": 40}
"""rcutils' severities (RCUTILS_LOG_SEVERITY, rcutils/logging.h) by the names rclpy's logger gives its methods."""


class _Allocator(ctypes.Structure):
    """rcutils_allocator_t (rcutils/allocator.h): not read by a publish."""

    _fields_ = [("allocate", ctypes.c_void_p), ("deallocate", ctypes.c_void_p), ("reallocate", ctypes.c_void_p),
                ("zero_allocate", ctypes.c_void_p), ("state", ctypes.c_void_p)]


class _SerializedMessage(ctypes.Structure):
    """rcl_serialized_message_t, i.e. rcutils_uint8_array_t (rcutils/types/uint8_array.h)."""

    _fields_ = [("buffer", ctypes.c_void_p), ("buffer_length", ctypes.c_size_t),
                ("buffer_capacity", ctypes.c_size_t), ("allocator", _Allocator)]


_RCL.rcl_publish_serialized_message.argtypes = [ctypes.c_void_p, ctypes.POINTER(_SerializedMessage), ctypes.c_void_p]
_RCL.rcl_publish_serialized_message.restype = ctypes.c_int


class ParameterEvents:
    """Stands in for a node's ``_parameter_event_publisher``, which rclpy's parameter services publish
    each accepted set's rcl_interfaces/ParameterEvent through: the same event, in canonical CDR, sent
    through the publisher's rcl handle with the lock released."""

    def __init__(self, publisher) -> None:
        self.publisher = publisher
        """The node's rclpy publisher of the events, which sends them."""

    def publish(self, event) -> None:
        data = cdr.encode_parameter_event(event)
        buffer = ctypes.create_string_buffer(data, len(data))
        message = _SerializedMessage(ctypes.cast(buffer, ctypes.c_void_p), len(data), len(data), _Allocator())
        handle = self.publisher.handle
        with handle:  # the publisher is not destroyed during the send
            ret = _RCL.rcl_publish_serialized_message(handle.pointer, ctypes.byref(message), None)
        if ret != 0:
            raise RuntimeError(f"rcl_publish_serialized_message on {self.publisher.topic_name} returned {ret}")


def publish_parameter_events_unlocked(node) -> None:
    """From now on ``node`` (an rclpy Node) sends its parameter events with the lock released."""
    node._parameter_event_publisher = ParameterEvents(node._parameter_event_publisher)


class _LogLocation(ctypes.Structure):
    """rcutils_log_location_t (rcutils/logging.h)."""

    _fields_ = [("function_name", ctypes.c_char_p), ("file_name", ctypes.c_char_p), ("line_number", ctypes.c_size_t)]


_RCUTILS.rcutils_log.restype = None


def where(frame) -> tuple[str, str, int]:
    """The function, file and line a frame is at: a log line's place."""
    return frame.f_code.co_name, frame.f_code.co_filename, frame.f_lineno


def log(logger_name: str, level: str, text: str, place: tuple[str, str, int] | None = None) -> None:
    """One line of ``level`` (a key of SEVERITY) from the logger ``logger_name`` (a node's
    ``get_logger().name``), as rclpy's logger writes it (the console, /rosout, the log file) when
    the logger is enabled for it; ``place``: :func:`where` it is from (default: the caller)."""
    function, file, line = place or where(sys._getframe(1))
    location = _LogLocation(function.encode(), file.encode(), line)
    _RCUTILS.rcutils_log(ctypes.byref(location), SEVERITY[level], logger_name.encode(), b"%s", text.encode())
