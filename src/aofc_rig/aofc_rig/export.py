"""`rig bag export`: a recorded run for pandas, MATLAB or a spreadsheet.

Each topic becomes one table (rig_bag.tables), one file per topic under the output folder, named
after the topic (``/motor/command`` → ``motor/command.csv``). With ``--trajectory``, the run
instead becomes the one table that `rig sim` computes its metrics from
(aofc_experiments.trajectory.COLUMNS, TRAJECTORY_FILE): rebuilt from the loop's topics as a graph
run's probe rebuilds it (graph.rows.trajectory_rows), with Φ of (37) from the plant's and the
controller's parameters that the bag recorded. pyarrow writes both formats (CSV with every
float in its shortest exact form, Parquet with the types kept).
"""
from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from aofc_experiments import scenarios
from aofc_experiments.trajectory import Trajectory
from aofc_rig.graph.plan import SCENARIO_PARAMETERS, GraphError, scenario_of
from aofc_rig.graph.rows import trajectory_rows
from aofc_rig.replay import first_sample_ns
from rig_bag.bag import BagError
from rig_bag.parameter_log import parameters_in
from rig_bag.reader import BagInfo, iter_messages, select
from rig_bag.tables import BATCH_ROWS, Columns, Kinds, by_stamp, tables
from rig_common import messages, topics

TRAJECTORY_FILE = "trajectory"
"""The trajectory's file name under the output folder (and the format's suffix)."""


class TableFile:
    """One table's file of ``fmt``, "csv" or "parquet", written a record batch at a time (its folder
    made at the first): the types are the first batch's, or the table's ``kinds`` where given."""

    def __init__(self, path: Path, fmt: str) -> None:
        self.path, self._fmt = path, fmt
        self._writer = None

    def write(self, columns: Columns, kinds: Kinds | None = None) -> None:
        import pyarrow as pa

        types = {bool: pa.bool_(), int: pa.int64(), float: pa.float64(), str: pa.string()}
        kinds = kinds or {}
        table = pa.table({name: pa.array(values, type=types.get(kinds.get(name))) for name, values in columns.items()})
        if self._writer is None:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            if self._fmt == "csv":
                from pyarrow import csv

                self._writer = csv.CSVWriter(self.path, table.schema)
            else:
                from pyarrow import parquet

                self._writer = parquet.ParquetWriter(self.path, table.schema)
            self._schema = table.schema
        elif not table.num_rows:
            return
        self._writer.write_table(table.cast(self._schema) if table.schema != self._schema else table)

    def discard(self) -> None:
        """Forget what was written: the table is written again from its start."""
        if self._writer is not None:
            self._writer.close()
            self._writer = None
            self.path.unlink()

    def close(self) -> None:
        if self._writer is not None:
            self._writer.close()
            self._writer = None


def write(columns: Columns, path: Path, fmt: str) -> Path:
    """One table as a file of ``fmt``, "csv" or "parquet" (its folder made)."""
    table = TableFile(path, fmt)
    table.write(columns)
    table.close()
    return path


def _empty_folder(out: Path) -> None:
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise BagError(f"--out {out}: exists and is not an empty folder (export writes a new one)")


def export_tables(info: BagInfo, out: Path, names: list[str], fmt: str) -> dict[str, tuple[Path, int]]:
    """Every chosen topic's table under ``out``: {topic: (file, rows)}, streamed (rig_bag.tables)."""
    chosen = [t.name for t in select(info, names)]
    _empty_folder(out)
    paths = {name: out / f"{name.lstrip('/')}.{fmt}" for name in chosen}
    rows = tables(info, chosen, lambda name: TableFile(paths[name], fmt))
    return {name: (paths[name], rows[name]) for name in chosen}


def recorded_scenario(info: BagInfo) -> tuple[scenarios.Scenario, list[str]]:
    """The scenario the bag's loop nodes ran: their parameters in force at its first sample, on
    the defaults of the proposed scheme; and the loop nodes whose parameters the bag lacks (their
    defaults assumed)."""
    first = first_sample_ns(info)
    by_node = {node.rpartition("/")[2]: record for node, record in parameters_in(info).items()}
    values = {node: by_node[node].at(first) for node in SCENARIO_PARAMETERS if node in by_node and first is not None}
    base = scenarios.get("proposed")
    try:
        scenario = scenario_of(base, values)
    except (TypeError, ValueError) as error:
        raise BagError(f"{info.path}: the recorded parameters make no scenario: {error}") from None
    return replace(scenario, name="recorded", description=f"the run recorded in {info.path}"), \
        [node for node in SCENARIO_PARAMETERS if node not in values]


def _first_stamp(info: BagInfo, topic: topics.Topic) -> int | None:
    """The stamp of the topic's first message with this rig's entries (None: it has none)."""
    read = messages.layout(topic).read
    for _, _, message in iter_messages(info, topics=["/" + topic.name]):
        found = read(message.data)
        if found is not None:
            return found[0]
    return None


def _foreign(info: BagInfo) -> BagError | None:
    foreign = ["/" + t.name for t in topics.SAMPLES if _first_stamp(info, t) is None]
    return BagError(f"--trajectory: no message on {foreign} has the entries this rig's loop topics have "
                    "(docs/operating.md, \"Topics\"): a bag of another version of the rig?") if foreign else None


def export_trajectory(info: BagInfo, out: Path, fmt: str) -> tuple[Path, int, list[str]]:
    """The bag's run as `rig sim` sees it (graph.rows.trajectory_rows; lockstep if its stamps are
    simulated time), streamed into the trajectory's file under ``out`` a batch of rows at a time;
    the file, its rows, and the loop nodes whose parameters it assumed."""
    present = {t.name for t in info.topics}
    missing = ["/" + t.name for t in topics.SAMPLES if "/" + t.name not in present]
    if missing:
        raise BagError(f"--trajectory: the bag lacks {missing}; record every loop topic")
    scenario, assumed = recorded_scenario(info)
    _empty_folder(out)
    first = _first_stamp(info, topics.ENCODERS)
    if first is None:
        raise _foreign(info)
    table = TableFile(out / f"{TRAJECTORY_FILE}.{fmt}", fmt)
    rows, batch = 0, []
    try:
        for row in trajectory_rows(scenario, by_stamp(info, topics.SAMPLES), first < messages.WALL_CLOCK_NS):
            batch.append(row)
            if len(batch) == BATCH_ROWS:
                table.write(_columns(scenario, batch))
                rows, batch = rows + len(batch), []
        if batch:
            table.write(_columns(scenario, batch))
            rows += len(batch)
        if not rows:
            raise _foreign(info) or BagError("--trajectory: no sample of the bag was answered on every loop topic")
    except GraphError as error:
        table.discard()
        raise _foreign(info) or BagError(f"--trajectory: {error}") from None
    finally:
        table.close()
    return table.path, rows, assumed


def _columns(scenario, batch: list) -> Columns:
    return {name: values.tolist() for name, values in Trajectory.from_rows(scenario, batch).data.items()}
