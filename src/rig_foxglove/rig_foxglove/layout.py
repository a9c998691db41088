"""The Foxglove layout shipped with the rig (layouts/rig_live.json), built with the SDK's own
layout model (foxglove.layouts) from the topic definitions, so that a plot's message path names
the entry it means (``/controller/internals.position[3]`` is y_m because INTERNALS says so).
`rig config` writes the file, `rig config --check` fails when it is stale, and
`rig config --layout-ns NS OUT` writes it for a rig under the namespace NS.

The file is in the format that "Import from file…" reads, which is the format the apps export:
{configById, layout, globalVariables, userNodes, playbackConfig}, with the panels in a binary
split tree (:func:`importable`). Lichtblick (1.28.1 on) refuses any other shape, and Foxglove
Studio 1.x and older Lichtblick import the SDK model's own JSON ({version, content}) as an empty
layout (docs/live-view.md, "Which viewers, and what was checked").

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
ROSOUT = "/rosout"
"""The nodes' log, which the Log panel shows (absolute in every namespace, as rcl publishes it)."""
PANEL_IDS = {"DiagnosticsSummary": "DiagnosticSummary", "Log": "RosOut"}
"""Where the SDK model's panel type differs from the id the apps give the same panel in an
imported file (Lichtblick's panels/index.ts and Studio 1.x's: the Log panel keeps its old name)."""
TITLE_KEYS = ("foxglovePanelTitle", "lichtblickPanelTitle")
"""Where a panel's title goes in an imported file: Foxglove's config key, and Lichtblick's."""
SERIES = {"enabled": True, "timestampMethod": "receiveTime"}
"""What each Plot series needs in an imported file: an app plots no series without ``enabled``
(the defaults are merged into a panel's config, not into each series)."""


def resolved(topic: topics.Topic, namespace: str = "/") -> str:
    """A topic's full name under ``namespace``, as the bridge names its channel."""
    return topic.name if topic.name.startswith("/") else f"{namespace.rstrip('/')}/{topic.name}"


def path(topic: topics.Topic, entry: str, namespace: str = "/") -> str:
    """The message path of one named entry of a JointState topic."""
    return f"{resolved(topic, namespace)}.{topic.field}[{topic.names.index(entry)}]"


def entry(message_path: str) -> tuple[topics.Topic, int]:
    """The topic and entry index a message path of :func:`path` names; ValueError otherwise."""
    name, _, rest = message_path.partition(".")
    found = [t for t in topics.SAMPLES if "/" + t.name == name and rest.startswith(t.field + "[")]
    index = rest.removeprefix(found[0].field + "[").removesuffix("]") if found else ""
    if not index.isdigit() or int(index) >= len(found[0].names):
        raise ValueError(f"{message_path!r} names no entry of a loop topic")
    return found[0], int(index)


def panels(layout_json: dict) -> list[tuple[str, dict]]:
    """(panel id, config) of an imported layout's panels, in the order of its split tree."""
    def leaves(node) -> list[str]:
        return [node] if isinstance(node, str) else leaves(node["first"]) + leaves(node["second"])
    return [(panel, layout_json["configById"][panel]) for panel in leaves(layout_json["layout"])]


def plots(layout_json: dict) -> list[dict]:
    """The configs of an imported layout's Plot panels, in order."""
    return [config for panel, config in panels(layout_json) if panel.partition("!")[0] == "Plot"]


def _plot(title: str, unit: str, series: list[tuple[topics.Topic, str, str]], namespace: str) -> fl.PlotPanel:
    return fl.PlotPanel(title=title, config=fl.PlotConfig(
        paths=[fl.PlotSeries(value=path(topic, entry, namespace), label=label) for topic, entry, label in series],
        y_axis_label=unit, show_legend=True, legend_display="top", show_plot_values_in_legend=True,
        time_window_mode="sliding", following_view_width=10.0))


def _row(*contents, proportions=None) -> fl.SplitContainer:
    proportions = proportions or [1] * len(contents)
    return fl.SplitContainer(direction="row", items=[fl.SplitItem(proportion=p, content=c)
                                                     for p, c in zip(proportions, contents, strict=True)])


PAPER_LABELS = {"u_lc": "u_lc (lead)", "u_dc": "u_dc (internal loop)", "u_nn": "u_nn (NN)"}
"""The paper's controller's parts, as the control-parts panel labels them (another controller's by name)."""
ERRORS = ("e_1", "e_hat1")
"""The internals the errors panel shows, of those the controller has."""
NOT_PARTS = ("y_m", "e_1", "e_hat1", "e_hat2")
"""The paper's internals that are no voltage: left out of the control-parts panel."""


def layout(namespace: str = "/", internals: tuple[str, ...] | None = None) -> fl.Layout:
    """Tracking (y_d, y, and y_m of a controller that has one), voltages (u, g(u)), the control
    parts (the controller's internals by name: the paper's u_lc, u_dc, u_nn; for a controller
    without internals, its command u), the errors (e_1 and the observer's estimate, for a controller
    that has them), the nodes' diagnostics, their log and the Parameters panel, for the rig under
    ``namespace`` whose controller has ``internals`` (default: the paper's). Phi of (37) needs the
    plant's state: it is in `rig paper`'s figures, not live."""
    disk3, motor = topics.DISKS[2], topics.MOTOR[0]
    inside = topics.INTERNALS_TOPIC if internals is None else topics.internals_topic(internals)
    names = inside.names[:-1]
    tracking = _plot("tracking: y_d, y (disk 3)" + (", y_m" if "y_m" in names else ""), "rad", [
        (topics.REFERENCE, disk3, "y_d"), (topics.ENCODERS, disk3, "y"),
        *[(inside, "y_m", "y_m")][:"y_m" in names]], namespace)
    voltage = _plot("voltage: u and g(u)", "V", [
        (topics.COMMAND, motor, "u (commanded)"), (topics.APPLIED, motor, "g(u) (applied)")], namespace)
    errors = [name for name in ERRORS if name in names]
    own = [name for name in names if name not in NOT_PARTS]
    parts = _plot(f"control parts: {', '.join(own)}" if own else "control parts: u (no internals)", "V",
                  [(inside, name, PAPER_LABELS.get(name, name)) for name in own] or
                  [(topics.COMMAND, motor, "u (commanded)")], namespace)
    said = "e_1 and the observer's e_hat1" if errors == list(ERRORS) else ", ".join(errors)
    middle = _row(parts, _plot(f"errors: {said}", "rad", [(inside, name, name) for name in errors],
                               namespace)) if errors else _row(parts)
    diagnostics = fl.DiagnosticsSummaryPanel(title="nodes", config=fl.DiagnosticsSummaryConfig(
        topic_to_render=resolved(topics.DIAGNOSTICS, namespace), sort_by_level=True, seconds_until_stale=5.0))
    log = fl.LogPanel(title="log", config=fl.LogConfig(topic_to_render=ROSOUT, min_log_level=1, search_terms=[]))
    return fl.Layout(content=fl.SplitContainer(direction="column", items=[
        fl.SplitItem(proportion=3, content=_row(tracking, voltage, proportions=[2, 1])),
        fl.SplitItem(proportion=2, content=middle),
        fl.SplitItem(proportion=2, content=_row(diagnostics, log, fl.ParametersPanel(title="parameters"),
                                                proportions=[2, 3, 2])),
    ]))


def importable(model: dict) -> dict:
    """The SDK model's JSON ({content: a split tree of panels}) as an importable file: each panel in
    configById under an id "<app's panel type>!<n>", its title in TITLE_KEYS, each Plot series
    with SERIES; each n-way split as binary first/second nodes whose splitPercentage is the first
    item's share of the proportions."""
    config_by_id: dict[str, dict] = {}

    def node(content: dict):
        if content["type"] == "split":
            return split(content["direction"], content["items"])
        panel = f"{PANEL_IDS.get(content['panelType'], content['panelType'])}!{len(config_by_id) + 1}"
        config = dict(content.get("config", {}))
        if content["panelType"] == "Plot":
            config["paths"] = [{**series, **SERIES} for series in config["paths"]]
        config_by_id[panel] = {**config, **dict.fromkeys(TITLE_KEYS, content.get("title"))}
        return panel

    def split(direction: str, items: list[dict]):
        if len(items) == 1:
            return node(items[0]["content"])
        first = node(items[0]["content"])
        share = items[0]["proportion"] / sum(item["proportion"] for item in items)
        return {"first": first, "second": split(direction, items[1:]), "direction": direction,
                "splitPercentage": round(100 * share, 3)}

    tree = node(model["content"])
    return {"configById": config_by_id, "globalVariables": {}, "userNodes": {}, "playbackConfig": {"speed": 1},
            "layout": tree}


def text(namespace: str = "/", internals: tuple[str, ...] | None = None) -> str:
    """The layout file's content for the rig under ``namespace`` whose controller has ``internals``
    (default: the paper's): importable JSON, indented for review."""
    return json.dumps(importable(json.loads(layout(namespace, internals).to_json())), indent=2) + "\n"
