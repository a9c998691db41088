"""The Foxglove layout shipped with the rig (layouts/rig_live.json), built with the SDK's own
layout model (foxglove.layouts) from the topic definitions, so that a plot's message path names
the entry it means (``/controller/internals.position[3]`` is y_m because INTERNALS says so).
`rig config` writes the file, `rig config --check` fails when it is stale.

The same layout shows a live connection to the bridge and a recorded bag opened in Foxglove:
every series is plotted against receive time (live: arrival at the bridge; a bag: its log time).
"""
from __future__ import annotations

import json
from pathlib import Path

import foxglove.layouts as fl

from rig_common import topics

LAYOUT_FILE = Path(__file__).resolve().parent.parent / "layouts" / "rig_live.json"
"""In the package's source folder (installed to share/rig_foxglove/layouts)."""


def path(topic: topics.Topic, entry: str) -> str:
    """The message path of one named entry of a JointState topic."""
    return f"/{topic.name.lstrip('/')}.{topic.field}[{topic.names.index(entry)}]"


def entry(message_path: str) -> tuple[topics.Topic, int]:
    """The topic and entry index a message path of :func:`path` names; ValueError otherwise."""
    name, _, rest = message_path.partition(".")
    found = [t for t in topics.SAMPLES if "/" + t.name == name and rest.startswith(t.field + "[")]
    index = rest.removeprefix(found[0].field + "[").removesuffix("]") if found else ""
    if not index.isdigit() or int(index) >= len(found[0].names):
        raise ValueError(f"{message_path!r} names no entry of a loop topic")
    return found[0], int(index)


def plots(layout_json: dict) -> list[dict]:
    """The Plot panels of a layout, in order (depth first through its split containers)."""
    content = layout_json.get("content", layout_json)
    if content.get("type") == "split":
        return [panel for item in content["items"] for panel in plots(item)]
    return [content] if content.get("panelType") == "Plot" else []


def _plot(title: str, unit: str, series: list[tuple[topics.Topic, str, str]]) -> fl.PlotPanel:
    return fl.PlotPanel(title=title, config=fl.PlotConfig(
        paths=[fl.PlotSeries(value=path(topic, entry), label=label) for topic, entry, label in series],
        y_axis_label=unit, show_legend=True, legend_display="top", time_window_mode="sliding",
        following_view_width=10.0))


def _row(*panels, proportions=None) -> fl.SplitContainer:
    proportions = proportions or [1] * len(panels)
    return fl.SplitContainer(direction="row", items=[fl.SplitItem(proportion=p, content=c)
                                                     for p, c in zip(proportions, panels, strict=True)])


def layout() -> fl.Layout:
    """Tracking (y_d, y, y_m), voltages (u, g(u)), the compensators (u_lc, u_dc, u_nn), the
    errors (e_1 and the observer's estimate), the nodes' diagnostics and the Parameters panel.
    Phi of (37) needs the plant's state: it is in `rig paper`'s figures, not live."""
    disk3, motor, internals = topics.DISKS[2], topics.MOTOR[0], topics.INTERNALS_TOPIC
    tracking = _plot("tracking: y_d, y (disk 3), y_m", "rad", [
        (topics.REFERENCE, disk3, "y_d"), (topics.ENCODERS, disk3, "y"), (internals, "y_m", "y_m")])
    voltage = _plot("voltage: u and g(u)", "V", [
        (topics.COMMAND, motor, "u (commanded)"), (topics.APPLIED, motor, "g(u) (applied)")])
    parts = _plot("control parts: u_lc, u_dc, u_nn", "V", [
        (internals, "u_lc", "u_lc (lead)"), (internals, "u_dc", "u_dc (internal loop)"),
        (internals, "u_nn", "u_nn (NN)")])
    errors = _plot("errors: e_1 and the observer's e_hat1", "rad", [
        (internals, "e_1", "e_1"), (internals, "e_hat1", "e_hat1")])
    diagnostics = fl.DiagnosticsSummaryPanel(title="nodes", config=fl.DiagnosticsSummaryConfig(
        topic_to_render=topics.DIAGNOSTICS.name, sort_by_level=True, seconds_until_stale=5.0))
    return fl.Layout(content=fl.SplitContainer(direction="column", items=[
        fl.SplitItem(proportion=3, content=_row(tracking, voltage, proportions=[2, 1])),
        fl.SplitItem(proportion=2, content=_row(parts, errors)),
        fl.SplitItem(proportion=2, content=_row(diagnostics, fl.ParametersPanel(title="parameters"))),
    ]))


def text() -> str:
    """The layout file's content: the layout's JSON, indented for review."""
    return json.dumps(json.loads(layout().to_json()), indent=2) + "\n"
