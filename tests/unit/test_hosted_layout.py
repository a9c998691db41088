"""The live layout for a hosted controller: its control-parts panel reads the controller's internals
by name from controller/internals as the node publishes them; a controller without internals gets
its command there; the paper's layout is the shipped one."""
import json

from rig_controllers.pid import Pid

from rig_common import topics
from rig_common.cdr import JointStateLayout
from rig_foxglove import layout


def _plots(internals):
    return {config["foxglovePanelTitle"]: config["paths"]
            for config in layout.plots(json.loads(layout.text("/", internals)))}


def test_the_parts_panel_reads_each_internal_of_a_hosted_controller_where_its_node_puts_it():
    plots = _plots(Pid.INTERNALS)
    parts = plots["control parts: u_p, u_i, u_d, v"]
    published = topics.internals_topic(Pid.INTERNALS)
    values = (0.1, 0.2, 0.3, 0.4, 1.0)  # u_p, u_i, u_d, v, y_d as the node publishes them
    _, read = JointStateLayout(published.names, "position").read(
        JointStateLayout(published.names, "position").encode(7, values))
    for series in parts:
        index = int(series["value"].removeprefix("/controller/internals.position[").removesuffix("]"))
        assert read[index] == values[Pid.INTERNALS.index(series["label"])]
    assert not any(title.startswith("errors") for title in plots)
    assert [s["value"] for s in plots["tracking: y_d, y (disk 3)"]] == ["/reference.position[0]",
                                                                        "/encoders.position[2]"]


def test_a_controller_without_internals_gets_its_command_in_the_parts_panel():
    plots = _plots(())
    assert [s["value"] for s in plots["control parts: u (no internals)"]] == ["/motor/command.effort[0]"]


def test_the_paper_s_internals_give_the_shipped_layout():
    assert layout.text("/", tuple(topics.INTERNALS[:-1])) == layout.text("/") == layout.LAYOUT_FILE.read_text()
