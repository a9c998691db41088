"""The `rig` command's arguments: every subcommand, its flags and their checks."""
from __future__ import annotations

import argparse
from pathlib import Path

from aofc_rig.graph.layouts import DEFAULT_LAYOUT, LAYOUTS, OBSERVER_PRIORITY
from aofc_rig.operate.daemon import IDLE_S
from rig_bag.storage import DEFAULT_PRESET, PRESETS
from rig_common.lockstep import PACE_MAX

EXIT_USAGE = 2
LIVE_PORT = 8765
"""Foxglove's default port for a WebSocket connection."""
BENCH_REALTIME_S = 30.0
BENCH_REPEAT = 3
"""`rig bench`'s realtime part: three 30-s runs, each beside its floor, a median and a worst run."""


RUN_S = 3600.0
"""The longest run a flag accepts: an hour of 1-kHz steps (the headless loop keeps its trajectory,
0.86 MB per simulated second measured, so about 3 GB)."""
WAIT_S = 86400.0
"""The longest wait or idle time a flag accepts: a day."""
MANY = 1_000_000
"""The largest count a flag accepts (runs, readings, messages, workers, repeats)."""
SEED_MAX = 2**32 - 1
"""numpy's seeds are 32-bit."""
CLOCK_HZ = 40.0
"""`rig bag play --clock` without a rate publishes /clock at 40 Hz, as `ros2 bag play --clock` does
(ros2/rosbag2, ros2bag/verb/play.py: nargs='?', const=40)."""
CLOCK_MAX_HZ = 10_000.0
"""The fastest /clock `--clock` takes: ten ticks a recorded millisecond."""
EXPORT_FORMATS = ("csv", "parquet")
"""The file formats `rig bag export` writes (aofc_rig.export)."""


def _positive(high: float, what: str, zero: str | None = None):
    """An argument type: a finite number (``what``) > 0 and at most ``high``; with ``zero`` (what 0
    means), 0 as well."""
    low = f">= 0 ({zero})" if zero else "> 0"

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
        if not (0.0 < value <= high or (zero and value == 0.0)):
            raise argparse.ArgumentTypeError(f"must be {what} {low} and at most {high:g}, got {text!r}")
        return value
    return parse


def _seconds(high: float):
    """An argument type: a finite number of seconds > 0 and at most ``high``."""
    return _positive(high, "a number of seconds")


def _count(low: int, high: int, what: str = "an integer"):
    """An argument type: an integer from ``low`` to ``high``."""
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
        if not low <= value <= high:
            raise argparse.ArgumentTypeError(f"must be {what} from {low} to {high}, got {text!r}")
        return value
    return parse


_rate = _positive(CLOCK_MAX_HZ, "a rate in Hz")
_priority = _count(0, 99)
_port = _count(0, 65535, "a TCP port")
_run_seconds = _seconds(RUN_S)
_wait_seconds = _seconds(WAIT_S)
_many = _count(1, MANY)
_seed = _count(0, SEED_MAX)
_factor = _positive(PACE_MAX, "a real-time factor", zero="no limit")


def _setting(text: str) -> tuple[str, object]:
    """KEY=VALUE, the value as YAML reads it (true, 1, 0-1)."""
    import yaml

    key, sep, value = text.partition("=")
    if not sep or not key:
        raise argparse.ArgumentTypeError(f"expected KEY=VALUE, got {text!r}")
    return key, yaml.safe_load(value) if value else ""


def _storage(parser: argparse.ArgumentParser) -> None:
    """How the recorder stores the bag, with `ros2 bag record`'s flags (rig_bag.storage)."""
    group = parser.add_argument_group("bag storage (as ros2 bag record's)")
    group.add_argument("--storage-preset-profile", choices=PRESETS, default=DEFAULT_PRESET,
                       help=f"chunk compression of the bag's MCAP files (default {DEFAULT_PRESET})")
    group.add_argument("--max-bag-size", type=_count(0, 2**63 - 1), default=0, metavar="BYTES",
                       help="split the bag into a new file once the open one holds BYTES (default 0: never)")
    group.add_argument("--max-bag-duration", type=_count(0, 2**31 - 1), default=0, metavar="S",
                       help="split the bag into a new file once the open one spans S seconds (default 0: never)")


def _live(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--live", type=_port, nargs="?", const=LIVE_PORT, default=None, metavar="PORT",
                        help=f"serve the graph to the Foxglove app while it runs: the Foxglove bridge in a process "
                             f"of its own on ws://127.0.0.1:PORT (default {LIVE_PORT}; 0: any free port)")


class _OneLineErrors(argparse.ArgumentParser):
    """Usage mistakes print one line naming what is wrong (and `--help` the rest)."""

    def error(self, message: str):
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


class _Pairs(argparse.Action):
    """`rig param set NODE NAME VALUE [NAME VALUE ...]`: every pair, by name, as ``pairs``."""

    def __call__(self, parser, namespace, values, option_string=None) -> None:
        words = [namespace.name, namespace.value, *values]
        if len(words) % 2:
            parser.error(f"parameter {words[-1]!r} has no value: give NAME VALUE pairs")
        names = words[::2]
        twice = sorted({name for name in names if names.count(name) > 1})
        if twice:
            parser.error(f"parameter {twice[0]!r} is named twice")
        namespace.pairs = dict(zip(names, words[1::2], strict=True))


def _operator_commands(sub, reach: argparse.ArgumentParser) -> None:
    """`rig topic`, `rig node`, `rig param`, `rig diag` and `rig daemon`: a running graph from a
    terminal, as their ros2cli namesakes (aofc_rig.operate.session, aofc_rig.operate.daemon)."""
    terminal = argparse.ArgumentParser(add_help=False, parents=[reach])
    terminal.add_argument("--spin-time", type=_wait_seconds, default=3.0, metavar="S",
                          help="seconds a new session spends discovering the graph before a listing (and `diag`) "
                               "answers, at least (default 3)")
    terminal.add_argument("--timeout", type=_wait_seconds, default=5.0, metavar="S",
                          help="seconds to wait for a named node or topic, for the rig's loop nodes before a "
                               "listing names the missing, or for an answer (default 5)")
    terminal.add_argument("--no-daemon", action="store_true",
                          help="discover the graph in this command instead of asking rig's daemon, which keeps "
                               "the graph between commands (started on first use, ended after "
                               f"{IDLE_S / 60:g} min idle)")

    def verbs(name: str, text: str) -> argparse._SubParsersAction:
        return sub.add_parser(name, help=text).add_subparsers(dest="verb", required=True,
                                                              parser_class=_OneLineErrors)

    topic = verbs("topic", "list, measure and print the graph's topics")
    listing = topic.add_parser("list", parents=[terminal], help="every topic of the graph")
    listing.add_argument("-t", "--show-types", action="store_true", help="also the message type")
    hz = topic.add_parser("hz", parents=[terminal], help="a topic's rate, every second, until Ctrl-C")
    hz.add_argument("topic", metavar="TOPIC")
    hz.add_argument("--window", "-w", type=_many, default=10000, metavar="N",
                    help="messages the statistics are taken over (default 10000)")
    hz.add_argument("--duration", type=_wait_seconds, default=None, metavar="S", help="stop after S seconds")
    echo = topic.add_parser("echo", parents=[terminal], help="print a topic's messages as YAML")
    echo.add_argument("topic", metavar="TOPIC")
    echo.add_argument("--once", action="store_true", help="print one message and exit")
    echo.add_argument("--field", default=None, metavar="NAME", help="print only this field (dotted: header.stamp)")

    node = verbs("node", "list the graph's nodes and what each offers")
    node.add_parser("list", parents=[terminal], help="every node of the graph")
    info = node.add_parser("info", parents=[terminal], help="a node's publishers, subscribers and services")
    info.add_argument("node", metavar="NODE")

    param = verbs("param", "list, get, set and dump a running node's parameters")
    plist = param.add_parser("list", parents=[terminal], help="the parameters of one node or of every node")
    plist.add_argument("node", nargs="?", default=None, metavar="NODE")
    get = param.add_parser("get", parents=[terminal], help="one parameter's value")
    get.add_argument("node", metavar="NODE")
    get.add_argument("name", metavar="NAME")
    put = param.add_parser("set", parents=[terminal], help="change a parameter (the node may refuse, with a reason)")
    put.add_argument("node", metavar="NODE")
    put.add_argument("name", metavar="NAME")
    put.add_argument("value", metavar="VALUE", help="YAML: 1 is an integer (taken as 1.0 for a float), true a bool")
    put.add_argument("pairs", nargs="*", metavar="NAME VALUE", action=_Pairs,
                     help="more parameters of the same node, in pairs, set in this order in one request (as "
                          "ros2cli's `ros2 param set` takes them from Rolling on); a line for each")
    dump = param.add_parser("dump", parents=[terminal], help="every parameter, as a params file the node loads")
    dump.add_argument("node", metavar="NODE")
    dump.add_argument("--output", type=Path, default=None, metavar="FILE", help="write it here (default: stdout)")

    diag = sub.add_parser("diag", parents=[terminal],
                          help="every node's level, rate, latency p99, misses and message, refreshed each second")
    diag.add_argument("--once", action="store_true",
                      help="print the table once and exit: 0 if every node is OK, 1 otherwise")

    daemon = sub.add_parser("daemon", help="start, stop or show rig's daemon, which keeps the graph between "
                                           "operator commands").add_subparsers(dest="verb", required=True,
                                                                               parser_class=_OneLineErrors)
    begin = daemon.add_parser("start", parents=[reach], help="start it (the operator commands do on first use)")
    begin.add_argument("--idle", type=_wait_seconds, default=IDLE_S, metavar="S",
                       help=f"seconds without a request after which it ends (default {IDLE_S:g})")
    daemon.add_parser("stop", parents=[reach], help="end it")
    daemon.add_parser("status", parents=[reach], help="whether it runs: its pid, age and the nodes it sees")


def _scheduler(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--scheduler", default=None, metavar="ADDRESS",
                        help="run the batches on the Dask cluster of this scheduler (tcp://HOST:8786) instead of "
                             "local processes")


def _reading(parser: argparse.ArgumentParser) -> None:
    from aofc_experiments.readings import PRESETS

    parser.add_argument("--reading", default="default", choices=list(PRESETS), metavar="NAME",
                        help=f"a named reading of the paper's open choices (Q, d, sigmoid slope, N_hat(0), "
                             f"discretization) and departures from its printed values (fig12): one of "
                             f"{', '.join(PRESETS)} (default: default; docs/study.md)")


OPERATOR_COMMANDS = ("topic", "node", "param", "diag", "daemon")
"""The subcommands :func:`operator_parser` knows (`_operator_commands`)."""


def _top() -> tuple[argparse.ArgumentParser, argparse._SubParsersAction, argparse.ArgumentParser]:
    """`rig` without its subcommands: the parser, its subcommands' action, and the --network flag
    every command that joins the graph takes."""
    parser = _OneLineErrors(prog="rig", description=(
        "Emulated ECP 205 torsional pendulum running the augmented adaptive output-feedback "
        "controller of the paper."))
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_OneLineErrors)
    reach = argparse.ArgumentParser(add_help=False)
    reach.add_argument("--network", action="store_true",
                       help="let the graph be discovered from other machines (default: this host only, "
                            "ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST)")
    return parser, sub, reach


def operator_parser() -> argparse.ArgumentParser:
    """`rig` with the operator commands alone, the same as in :func:`parser`: what a `rig node
    list` parses its arguments with, without importing the scenarios (numpy and the models: 0.1-0.2
    s of the command's start-up, which the daemon's answer does not need)."""
    parser, sub, reach = _top()
    _operator_commands(sub, reach)
    return parser


def _controller(command: argparse.ArgumentParser) -> None:
    command.add_argument("--controller", default="aofc", metavar="NAME",
                         help="the controller the rig runs: a name registered under the entry-point group "
                              "rig.controllers (`rig controller list`: aofc, the paper's, dob, pid, ...) or "
                              "module:Class (default: aofc; docs/controllers.md)")


def parser() -> argparse.ArgumentParser:
    """`rig` and every subcommand."""
    from aofc_experiments import scenarios
    from aofc_experiments.readings import DEFAULT_BUDGET as STUDY_BUDGET, SPACES

    parser, sub, reach = _top()
    sched = argparse.ArgumentParser(add_help=False)
    sched.add_argument("--rt-priority", type=_priority, default=None, metavar="P",
                       help="SCHED_FIFO priority of the rig's node processes in realtime process runs (0: normal "
                            "scheduling; default 50)")
    sched.add_argument("--observer-priority", type=_priority, default=OBSERVER_PRIORITY, metavar="P",
                       help="SCHED_FIFO priority of the recorder's process in realtime process runs, below the "
                            f"loop's (0: normal scheduling; default {OBSERVER_PRIORITY})")
    sched.add_argument("--keep-awake", action="store_true",
                       help="realtime: keep every CPU awake with an idle spinner (SCHED_IDLE) for the run, so "
                            "that none halts while the loop waits on it (rig_common.machine)")
    sched.add_argument("--scheduling", nargs="+", default=[], metavar="KEY=VALUE", type=_setting,
                       help="more of the node processes' scheduling options (rig_common.node.SchedulingOptions: "
                            "gc_freeze, lock_memory, cpus, writer_priority, blas_threads, parameter_host), e.g. "
                            "lock_memory=true cpus=1")

    sim = sub.add_parser("sim", parents=[reach, sched], help="run one scenario and print its metrics")
    sim.add_argument("--headless", action="store_true", help="run the ROS-free closed loop instead of the graph")
    sim.add_argument("--mode", choices=("lockstep", "realtime"), default="lockstep",
                     help="graph timing: simulated time in lockstep (default) or the wall clock")
    sim.add_argument("--processes", action="store_true",
                     help="run the nodes as processes (default: one process, one executor)")
    sim.add_argument("--layout", type=int, choices=list(LAYOUTS), default=None, metavar="N",
                     help=f"with --processes: the four nodes in N processes, one of {', '.join(map(str, LAYOUTS))} "
                          f"(default {DEFAULT_LAYOUT}; 1: all four; 2: plant and amplifier, controller and reference; "
                          "4: one each, as by hand)")
    sim.add_argument("--scenario", default="proposed", choices=list(scenarios.SCENARIOS),
                     metavar="NAME", help=f"one of: {', '.join(scenarios.SCENARIOS)} (default: proposed)")
    _controller(sim)
    sim.add_argument("--duration", type=_run_seconds, default=None, metavar="S",
                     help=f"simulated seconds (default: {scenarios.DEFAULT_DURATION:g})")
    _reading(sim)
    sim.add_argument("--json", action="store_true", help="print the metrics as one JSON object")
    sim.add_argument("--real-time-factor", type=_factor, default=0.0, metavar="F",
                     help="lockstep: at most F simulated seconds per wall second, e.g. 1 to watch the run live "
                          "(default: as fast as the graph goes; the results are the same at any pace)")
    sim.add_argument("--set-at", nargs=4, action="append", default=[], metavar=("T", "NODE", "NAME", "VALUE"),
                     help="headless or lockstep: set NODE's parameter NAME (aofc_node's or reference_node's) to "
                          "VALUE from the first sample stamped at or after T seconds; repeatable. The same run every "
                          "time, in lockstep as headless")
    sim.add_argument("--record", type=Path, default=None, metavar="DIR",
                     help="record every topic of the graph run into this new bag directory (MCAP)")
    _storage(sim)
    sim.add_argument("--plot", type=Path, default=None, metavar="PNG",
                     help="also write a plot of y_d, y and y_m to this file")
    _live(sim)
    faults = sim.add_argument_group("fault injection (graph runs): a faulty link in front of the topic's reader")
    faults.add_argument("--fault-topic", default=None, metavar="TOPIC",
                        help="encoders, reference, motor/command or motor/applied")
    faults.add_argument("--drop", type=float, default=0.0, metavar="P", help="probability a message is lost")
    faults.add_argument("--delay-ms", type=float, default=0.0, metavar="MS", help="fixed delay of every message")
    faults.add_argument("--jitter-ms", type=float, default=0.0, metavar="MS", help="further delay, uniform in [0, MS]")
    faults.add_argument("--fault-after", type=int, default=0, metavar="N", help="let the first N messages through")
    faults.add_argument("--fault-seed", type=int, default=0, metavar="S", help="seed of the losses and jitter")

    paper = sub.add_parser("paper", parents=[reach],
                           help="reproduce Section V: every scenario, metrics.json/md and Figs. 9-14")
    paper.add_argument("--out", type=Path, required=True, metavar="DIR",
                       help="folder for metrics.json, metrics.md, the figures and bags/<scenario>/")
    paper.add_argument("--headless", action="store_true",
                       help="run the ROS-free loop (default: the node graph in lockstep, each run recorded)")
    paper.add_argument("--scenario", nargs="+", default=list(scenarios.SCENARIOS), choices=list(scenarios.SCENARIOS),
                       metavar="NAME", help="run only these (default: all of them)")
    _controller(paper)
    paper.add_argument("--duration", type=_run_seconds, default=None, metavar="S",
                       help=f"simulated seconds of each run (default: {scenarios.DEFAULT_DURATION:g})")
    _reading(paper)

    sweep = sub.add_parser("sweep", help="baseline and proposed scheme over random plant variations (headless)")
    sweep.add_argument("--runs", type=_many, default=100, metavar="N", help="rigs to draw (default 100)")
    sweep.add_argument("--seed", type=_seed, default=0, metavar="S", help="seed of the draws (default 0)")
    sweep.add_argument("--out", type=Path, default=Path("out/sweep"), metavar="DIR",
                       help="folder for sweep.json, sweep.md and sweep.png (default: out/sweep)")
    sweep.add_argument("--duration", type=_run_seconds, default=scenarios.DEFAULT_DURATION, metavar="S",
                       help=f"simulated seconds of each run (default: {scenarios.DEFAULT_DURATION:g})")
    sweep.add_argument("--workers", type=_many, default=None, metavar="N",
                       help="batches to split the runs into, one per worker (default: one per core, or per thread "
                            "of the cluster with --scheduler)")
    sweep.add_argument("--controller", action="append", default=[], metavar="NAME",
                       help="also run controller NAME on each drawn rig, as a scheme of its name (repeatable; "
                            "docs/controllers.md)")
    _scheduler(sweep)

    study = sub.add_parser("study", help="which readings of the paper's open choices (or departures from its printed "
                                         "values) reproduce which claims of Section V (headless)")
    study.add_argument("--out", type=Path, required=True, metavar="DIR",
                       help="folder for study.json, study.md, study.png, findings.json and findings.png")
    study.add_argument("--budget", type=_many, default=STUDY_BUDGET, metavar="N",
                       help=f"readings to draw, besides the default one (default {STUDY_BUDGET}: "
                            "about 8 minutes on 2 cores)")
    study.add_argument("--seed", type=_seed, default=0, metavar="S", help="seed of the draws (default 0)")
    study.add_argument("--space", default="open", choices=list(SPACES),
                       help="what the readings vary: open (the paper's open choices, its printed values kept), "
                            "departures (Gamma_M, Gamma_N, k, the leak, the observer's poles, the NN's size and its "
                            "teaching signal, the open choices at their defaults) or all (both); default open")
    study.add_argument("--workers", type=_many, default=None, metavar="N",
                       help="local processes (default: one per core; ignored with --scheduler)")
    _scheduler(study)

    bag = sub.add_parser("bag", help="inspect, recover and replay recorded bags")
    bag_sub = bag.add_subparsers(dest="bag_command", required=True, parser_class=_OneLineErrors)
    info = bag_sub.add_parser("info", help="topics, types, counts, duration, rates and QoS of a bag")
    info.add_argument("bag", type=Path, metavar="BAG", help="bag directory (or its .mcap file)")
    info.add_argument("--json", action="store_true", help="print the summary as JSON")
    record = bag_sub.add_parser("record", parents=[reach],
                                help="record a running graph's topics into a new bag until Ctrl-C (ros2 bag record)")
    record.add_argument("topics", nargs="*", metavar="TOPIC", help="rig topics to record (a leading / optional)")
    record.add_argument("-a", "--all", action="store_true", help="record every rig topic")
    record.add_argument("-o", "--output", type=Path, required=True, metavar="DIR", help="new bag directory")
    record.add_argument("--use-sim-time", action="store_true",
                        help="log times from /clock (a lockstep graph's simulated time), not the wall clock")
    record.add_argument("--priority", type=_priority, default=OBSERVER_PRIORITY, metavar="P",
                        help=f"the recorder's SCHED_FIFO priority (0: normal scheduling; default {OBSERVER_PRIORITY}, "
                             "below a realtime loop's)")
    _storage(record)
    recover = bag_sub.add_parser("recover", help="rebuild a valid, indexed bag from an interrupted recording")
    recover.add_argument("source", type=Path, metavar="IN")
    recover.add_argument("target", type=Path, metavar="OUT", help="new bag directory")
    play = bag_sub.add_parser("play", parents=[reach],
                              help="republish a bag's messages with their recorded timing and QoS")
    play.add_argument("bag", type=Path, metavar="BAG")
    play.add_argument("--rate", type=float, default=1.0, help="playback speed factor (default 1)")
    play.add_argument("--topics", nargs="+", default=[], metavar="T", help="play only these topics")
    play.add_argument("--clock", type=_rate, nargs="?", const=CLOCK_HZ, default=0.0, metavar="HZ",
                      help=f"publish /clock at HZ (default {CLOCK_HZ:g}, as ros2 bag play) with the playback's "
                           "time (the recorded log times)")
    play.add_argument("--loop", action="store_true", help="play again and again until interrupted")
    play.add_argument("--remap", nargs="+", default=[], metavar="FROM:=TO", help="publish a topic under another name")
    play.add_argument("--wait-subscribers", type=_count(0, 1000), default=0, metavar="N",
                      help="start once every played topic has N subscribers (default 0: at once)")
    _live(play)
    replay = bag_sub.add_parser("replay-controller",
                                help="run a fresh controller on a bag's samples and compare its commands")
    replay.add_argument("bag", type=Path, metavar="BAG")
    replay.add_argument("--params", type=Path, default=None, metavar="FILE",
                        help="aofc_node parameter file (default: the controller's parameters recorded in the bag, "
                             "else its defaults)")
    replay.add_argument("--controller", default=None, metavar="NAME",
                        help="the controller to replay (default: the one the bag's aofc_node hosted, aofc for a bag "
                             "that does not say; docs/controllers.md)")
    replay.add_argument("--json", action="store_true", help="print the comparison as JSON")
    export = bag_sub.add_parser("export", help="write a bag's topics as tables (CSV or Parquet), one file per topic, "
                                               "or its trajectory, for pandas, MATLAB or a spreadsheet")
    export.add_argument("bag", type=Path, metavar="BAG")
    export.add_argument("--out", type=Path, required=True, metavar="DIR", help="new (or empty) folder for the files")
    export.add_argument("--topics", nargs="+", default=[], metavar="T", help="export only these topics")
    export.add_argument("--format", choices=EXPORT_FORMATS, default=EXPORT_FORMATS[0],
                        help=f"file format (default {EXPORT_FORMATS[0]})")
    export.add_argument("--trajectory", action="store_true",
                        help="write instead the run's trajectory: the columns rig sim computes its metrics from")

    _operator_commands(sub, reach)

    compare = sub.add_parser("compare", parents=[reach],
                             help="the same scenarios run by each controller: one table of rig paper's metrics and "
                                  "overlaid figures of tracking, u and g(u)")
    compare.add_argument("controllers", nargs="+", metavar="CTRL",
                         help="controllers: registered names (`rig controller list`) or module:Class")
    compare.add_argument("--scenario", nargs="+", default=None, choices=[n for n in scenarios.SCENARIOS
                                                                          if n != "nominal"],
                         metavar="NAME", help="the scenarios (default: proposed, large_ch, backlash, hysteresis, "
                                              "rate_limit, sensor_noise: one nonlinearity each)")
    compare.add_argument("--duration", type=_run_seconds, default=None, metavar="S",
                         help=f"simulated seconds of each run (default: {scenarios.DEFAULT_DURATION:g})")
    compare.add_argument("--lockstep", action="store_true",
                         help="run through the node graph in lockstep (the same numbers as the default headless loop)")
    compare.add_argument("--out", type=Path, required=True, metavar="DIR",
                         help="folder for compare.json, compare.md and compare_<scenario>.png")

    controller = sub.add_parser("controller", help="the controllers the rig can host (docs/controllers.md)")
    controller_sub = controller.add_subparsers(dest="controller_command", required=True, metavar="COMMAND")
    controller_sub.add_parser("list", help="the installed controllers: name, class, internals")
    new = controller_sub.add_parser("new", help="write a small ament_python package with a controller of your own, "
                                               "its entry point, a test and a params file (docs/controllers.md)")
    new.add_argument("name", metavar="NAME", help="the controller's (and package's) name, a lower-case identifier")
    new.add_argument("folder", type=Path, metavar="DIR", help="where the package's folder NAME is written")

    config = sub.add_parser("config", help="write every node's config/*.yaml from its parameter declarations, "
                                           "and the Foxglove layout")
    config.add_argument("--check", action="store_true",
                        help="write nothing; exit 1 naming the files that are not what would be written")
    config.add_argument("--layout-ns", default=None, metavar="NS",
                        help="write only the Foxglove layout, for a rig under the namespace NS, to OUT")
    config.add_argument("--controller", default=None, metavar="NAME",
                        help="with --layout-ns: the layout for a rig hosting controller NAME (its control-parts "
                             "panel shows that controller's internals by name; default: the paper's)")
    config.add_argument("out", nargs="?", type=Path, default=None, metavar="OUT",
                        help="with --layout-ns: the layout file to write (e.g. rig2.json)")

    bench = sub.add_parser("bench", parents=[reach, sched],
                           help="measure this machine: headless, lockstep and realtime graph (wall clock)")
    bench.add_argument("--scenario", default="proposed", choices=list(scenarios.SCENARIOS), metavar="NAME")
    _controller(bench)
    bench.add_argument("--duration", type=_run_seconds, default=None, metavar="S",
                       help="seconds of each realtime run (the node processes and the recorder's; default "
                            f"{BENCH_REALTIME_S:g}, with --soak 600)")
    bench.add_argument("--repeat", type=_many, default=BENCH_REPEAT, metavar="N",
                       help=f"runs of the realtime part, each beside its floor: the median and the worst "
                            f"(default {BENCH_REPEAT})")
    bench.add_argument("--load", type=_count(0, 64, "a number of processes"), default=0, metavar="K",
                       help="run the realtime part beside K CPU-bound processes at normal priority (default 0)")
    bench.add_argument("--layout", type=int, choices=list(LAYOUTS), nargs="+", default=[DEFAULT_LAYOUT], metavar="N",
                       help=f"the realtime part's layouts, each beside a floor of its shape (default {DEFAULT_LAYOUT}; "
                            "e.g. --layout 4 2 1)")
    bench.add_argument("--lockstep-duration", type=_run_seconds, default=scenarios.DEFAULT_DURATION,
                       metavar="S", help=f"simulated seconds of the headless and lockstep runs "
                                         f"(default {scenarios.DEFAULT_DURATION:g})")
    bench.add_argument("--json", action="store_true", help="print the figures as one JSON object")
    bench.add_argument("--graph", action="store_true", help="also compare the two executors (lockstep, 2 s)")
    bench.add_argument("--live", action="store_true",
                       help="only the live view's cost: the realtime loop without the Foxglove bridge, with it idle, "
                            "with a client at full rate and at max_rate_hz 50 (--duration each; default 20)")
    bench.add_argument("--plot", type=Path, default=None, metavar="PNG",
                       help="with --live: draw the Foxglove layout's plots from the frames the full-rate client "
                            "received, to this file")
    bench.add_argument("--soak", action="store_true",
                       help="only the soak test: realtime with recording; memory and lateness over time")
    bench.add_argument("--record", type=Path, default=None, metavar="DIR",
                       help="with --soak: keep the recorder's bag in this new directory (split at 1 GB) and measure "
                            "every rig bag tool on it")
    bench.add_argument("--tune", action="store_true",
                       help="only what tuning a running rig costs: per --layout, a realtime run without parameter "
                            "sets, one with a set every 0.5 s through `rig param set` and one through the Foxglove "
                            "bridge (the loop nodes' settable parameters in turn, each to a nearby value and back); "
                            "the loop's figures, each set's round trip and verdict (--duration each)")
    return parser
