"""What a run's report looks like outside Python: JSON without NaN (:func:`json_safe`), the
two-column text table `rig sim` prints (:func:`text`), and one convention for a number the run
cannot define (None, NaN or infinite; metrics.Undefined carries its reason): JSON null,
``null (reason)`` in text (:func:`text_cell`), ``n/a`` in markdown (:func:`markdown_cell`), never ``nan``."""
from __future__ import annotations

import math


def json_safe(report):
    """A non-finite number (a metric the run cannot define, a figure not measured, an overflow)
    becomes None, i.e. JSON null, at any depth of dicts and lists: JSON has no NaN."""
    if isinstance(report, dict):
        return {k: json_safe(v) for k, v in report.items()}
    if isinstance(report, list):
        return [json_safe(v) for v in report]
    return None if _undefined(report) else report


def text(report: dict[str, object]) -> str:
    """The report as a two-column table, a nested dict as indented rows under its key; a number
    the run cannot define is null, with the metric's reason when it has one (metrics.Undefined)."""
    rows = _rows(report, "")
    width = max(len(name) for name, _ in rows)
    return "\n".join(f"{name:{width}s}  {cell}".rstrip() for name, cell in rows)


def _rows(report: dict[str, object], indent: str) -> list[tuple[str, str]]:
    rows = []
    for key, value in report.items():
        if isinstance(value, dict) and value:
            rows += [(indent + key, ""), *_rows(value, indent + "  ")]
        else:
            rows.append((indent + key, "-" if isinstance(value, dict) else text_cell(value)))
    return rows


def _undefined(value: object) -> bool:
    return value is None or (isinstance(value, float) and not math.isfinite(value))


def text_cell(value: object, spec: str = ".6g") -> str:
    """A value in text: a float as ``spec``, an undefined number as null, with the metric's
    reason when it has one."""
    if _undefined(value):
        reason = getattr(value, "reason", None)
        return "null" if reason is None else f"null ({reason})"
    return format(value, spec) if isinstance(value, float) else str(value)


def markdown_cell(value: object, spec: str = ".3g") -> str:
    """A value in a markdown table: a float as ``spec``, an undefined number as n/a."""
    if _undefined(value):
        return "n/a"
    return format(value, spec) if isinstance(value, float) else str(value)
