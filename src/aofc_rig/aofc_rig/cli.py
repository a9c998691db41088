"""The `rig` command."""
from __future__ import annotations

import argparse
import json
import os
import signal
import sys
from pathlib import Path

from . import scenarios

EXIT_USAGE = 2


def _positive_seconds(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not (value > 0.0 and value < float("inf")):
        raise argparse.ArgumentTypeError(f"must be a finite number of seconds > 0, got {text!r}")
    return value


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be an integer >= 1, got {text!r}")
    return value


class _OneLineErrors(argparse.ArgumentParser):
    """Usage mistakes print one line naming what is wrong (and `--help` the rest)."""

    def error(self, message: str):
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _parser() -> argparse.ArgumentParser:
    parser = _OneLineErrors(prog="rig", description=(
        "Emulated ECP 205 torsional pendulum running the augmented adaptive output-feedback "
        "controller of the paper."))
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_OneLineErrors)
    reach = argparse.ArgumentParser(add_help=False)
    reach.add_argument("--network", action="store_true",
                       help="let the graph be discovered from other machines (default: this host only, "
                            "ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST)")

    sim = sub.add_parser("sim", parents=[reach], help="run one scenario and print its metrics")
    sim.add_argument("--headless", action="store_true", help="run the ROS-free closed loop instead of the graph")
    sim.add_argument("--mode", choices=("lockstep", "realtime"), default="lockstep",
                     help="graph timing: simulated time in lockstep (default) or the wall clock")
    sim.add_argument("--processes", action="store_true",
                     help="run the four nodes as four processes (default: one process, one executor)")
    sim.add_argument("--scenario", default="proposed", choices=list(scenarios.SCENARIOS),
                     metavar="NAME", help=f"one of: {', '.join(scenarios.SCENARIOS)} (default: proposed)")
    sim.add_argument("--duration", type=_positive_seconds, default=None, metavar="S",
                     help=f"simulated seconds (default: {scenarios.DEFAULT_DURATION:g})")
    sim.add_argument("--json", action="store_true", help="print the metrics as one JSON object")
    sim.add_argument("--record", type=Path, default=None, metavar="DIR",
                     help="record every topic of the graph run into this new bag directory (MCAP)")
    sim.add_argument("--plot", type=Path, default=None, metavar="PNG",
                     help="also write a plot of y_d, y and y_m to this file")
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
    paper.add_argument("--duration", type=_positive_seconds, default=None, metavar="S",
                       help=f"simulated seconds of each run (default: {scenarios.DEFAULT_DURATION:g})")

    sweep = sub.add_parser("sweep", help="baseline and proposed scheme over random plant variations (headless)")
    sweep.add_argument("--runs", type=_positive_int, default=100, metavar="N", help="rigs to draw (default 100)")
    sweep.add_argument("--seed", type=int, default=0, metavar="S", help="seed of the draws (default 0)")
    sweep.add_argument("--out", type=Path, default=Path("out/sweep"), metavar="DIR",
                       help="folder for sweep.json, sweep.md and sweep.png (default: out/sweep)")
    sweep.add_argument("--duration", type=_positive_seconds, default=scenarios.DEFAULT_DURATION, metavar="S",
                       help=f"simulated seconds of each run (default: {scenarios.DEFAULT_DURATION:g})")
    sweep.add_argument("--workers", type=_positive_int, default=None, metavar="N",
                       help="processes to use (default: one per core)")

    bag = sub.add_parser("bag", help="inspect, recover and replay recorded bags")
    bag_sub = bag.add_subparsers(dest="bag_command", required=True, parser_class=_OneLineErrors)
    info = bag_sub.add_parser("info", help="topics, types, counts, duration, rates and QoS of a bag")
    info.add_argument("bag", type=Path, metavar="BAG", help="bag directory (or its .mcap file)")
    info.add_argument("--json", action="store_true", help="print the summary as JSON")
    recover = bag_sub.add_parser("recover", help="rebuild a valid, indexed bag from an interrupted recording")
    recover.add_argument("source", type=Path, metavar="IN")
    recover.add_argument("target", type=Path, metavar="OUT", help="new bag directory")
    play = bag_sub.add_parser("play", parents=[reach],
                              help="republish a bag's messages with their recorded timing and QoS")
    play.add_argument("bag", type=Path, metavar="BAG")
    play.add_argument("--rate", type=float, default=1.0, help="playback speed factor (default 1)")
    play.add_argument("--topics", nargs="+", default=[], metavar="T", help="play only these topics")
    play.add_argument("--clock", action="store_true", help="publish /clock from the recorded log times")
    play.add_argument("--loop", action="store_true", help="play again and again until interrupted")
    play.add_argument("--remap", nargs="+", default=[], metavar="FROM:=TO", help="publish a topic under another name")
    play.add_argument("--wait-subscribers", type=int, default=0, metavar="N",
                      help="start once every played topic has N subscribers (default 0: at once)")
    replay = bag_sub.add_parser("replay-controller",
                                help="run a fresh controller on a bag's samples and compare its commands")
    replay.add_argument("bag", type=Path, metavar="BAG")
    replay.add_argument("--params", type=Path, default=None, metavar="FILE",
                        help="aofc_node parameter file (default: the controller's defaults)")
    replay.add_argument("--json", action="store_true", help="print the comparison as JSON")

    config = sub.add_parser("config", help="write every node's config/*.yaml from its parameter declarations")
    config.add_argument("--check", action="store_true",
                        help="write nothing; exit 1 naming the files that are not what would be written")

    bench = sub.add_parser("bench", parents=[reach],
                           help="measure this machine: headless, lockstep and realtime graph (wall clock)")
    bench.add_argument("--scenario", default="proposed", choices=list(scenarios.SCENARIOS), metavar="NAME")
    bench.add_argument("--duration", type=_positive_seconds, default=None, metavar="S",
                       help="seconds of the realtime run (four processes and the recorder; default 60, "
                            "with --soak 600)")
    bench.add_argument("--lockstep-duration", type=_positive_seconds, default=scenarios.DEFAULT_DURATION,
                       metavar="S", help=f"simulated seconds of the headless and lockstep runs "
                                         f"(default {scenarios.DEFAULT_DURATION:g})")
    bench.add_argument("--json", action="store_true", help="print the figures as one JSON object")
    bench.add_argument("--graph", action="store_true", help="also compare the two executors (lockstep, 2 s)")
    bench.add_argument("--soak", action="store_true",
                       help="only the soak test: realtime with recording; memory and lateness over time")
    return parser


def reach(args: argparse.Namespace) -> None:
    """Keep the graph on this host unless --network; say so, with the domain, on stderr. The
    node processes the graph starts inherit the environment."""
    if not args.network:
        os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    domain = os.environ.get("ROS_DOMAIN_ID", "0")
    where = "reachable from other machines" if args.network else "this host only (--network to open it)"
    print(f"rig: ROS 2 domain {domain}, discovery {os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE', 'SUBNET')}: "
          f"{where}", file=sys.stderr)


def _sim(args: argparse.Namespace) -> int:
    from . import experiment

    if args.headless and (args.processes or args.record is not None):
        print("rig sim: error: --processes and --record need the graph; drop --headless", file=sys.stderr)
        return EXIT_USAGE
    if args.headless and args.fault_topic is not None:
        print("rig sim: error: --fault-topic needs the graph; drop --headless", file=sys.stderr)
        return EXIT_USAGE
    mode = "headless" if args.headless else args.mode
    fault = None
    if args.fault_topic is not None:
        from pendulum_sim.link import LinkParams

        from .graph import Fault

        fault = Fault(args.fault_topic, LinkParams(args.drop, args.delay_ms, args.jitter_ms, args.fault_after,
                                                   args.fault_seed))
    if mode != "headless":
        if scenarios.get(args.scenario).nominal:
            raise ValueError("the nominal scenario has no rig to run a graph on: use --headless")
        reach(args)
    traj, report = experiment.evaluate(scenarios.get(args.scenario), args.duration, mode, args.processes,
                                       args.record, fault=fault)
    if args.json:
        print(json.dumps(experiment.json_safe(report)))
    else:
        for key, value in report.items():
            print(f"{key:18s} {value:.6g}" if isinstance(value, float) else f"{key:18s} {value}")
    if args.plot is not None:
        from . import plots

        print(f"plot: {plots.outputs(traj, args.plot).resolve()}", file=sys.stderr if args.json else sys.stdout)
    return 0


def _paper(args: argparse.Namespace) -> int:
    from . import paper

    result = paper.run(args.out, args.scenario, args.headless, args.duration,
                       on_start=(lambda: None) if args.headless else (lambda: reach(args)))
    print(paper.table(result.reports))
    print(f"metrics: {(result.out / 'metrics.json').resolve()}")
    print(f"figures: {result.out.resolve()} ({len(result.figures)} PNG files)")
    return 0


def _sweep(args: argparse.Namespace) -> int:
    import time

    from . import sweep

    start = time.perf_counter()
    rows = sweep.run(args.runs, args.seed, args.duration, args.workers)
    wall = time.perf_counter() - start
    text, png = sweep.write(rows, args.out, args.seed)
    print(text)
    print(f"{len(rows)} runs of {args.duration:g} s in {wall:.1f} s; table: {(args.out / 'sweep.md').resolve()}, "
          f"plot: {png.resolve()}")
    return 0


def _bag(args: argparse.Namespace) -> int:
    from rig_bag import reader

    from . import baginfo

    if args.bag_command == "info":
        info = reader.read_info(args.bag)
        print(json.dumps(baginfo.as_dict(info)) if args.json else baginfo.text(info))
    elif args.bag_command == "recover":
        info = reader.recover(args.source, args.target)
        print(f"recovered {info.message_count} messages into {info.path}")
    elif args.bag_command == "play":
        from rig_bag import player

        options = player.PlayOptions(args.rate, tuple(args.topics), args.clock, args.loop, tuple(args.remap),
                                     args.wait_subscribers)
        print(f"published {player.play(args.bag, options, on_start=lambda: reach(args))} messages")
    elif args.bag_command == "replay-controller":
        from . import replay

        result = replay.replay(args.bag, replay.params_from_file(args.params))
        if args.json:
            print(json.dumps(result))
        elif result["identical"]:
            print(f"identical: {result['compared']} commands")
        else:
            print(f"different: {result['differing']} of {result['compared']} commands; max |du| "
                  f"{result['max_abs_du']:.6g} V, rms {result['rms_du']:.6g} V, first at t = "
                  f"{result['first_difference_s']} s")
        return 0 if result["identical"] else 1
    return 0


def _bench(args: argparse.Namespace) -> int:
    from . import bench, experiment

    if args.scenario == "nominal":
        raise ValueError("the nominal scenario has no rig to run a graph on; choose another --scenario")
    reach(args)
    if args.soak:
        result = bench.soak(args.scenario, args.duration or 600.0)
        print(json.dumps(experiment.json_safe(result)) if args.json else bench.soak_text(result))
        return 0 if result["passed"] else 1
    result = bench.run(args.scenario, args.duration or 60.0, args.lockstep_duration, args.graph)
    print(json.dumps(experiment.json_safe(result)) if args.json else bench.text(result))
    return 0


def _config(args: argparse.Namespace) -> int:
    from . import configs

    root = configs.source_root()
    if args.check:
        stale = configs.stale(root)
        for path in stale:
            print(f"rig config: stale: {path} (run `rig config`)", file=sys.stderr)
        return 1 if stale else 0
    for path in configs.write(root):
        print(f"wrote {path}")
    return 0


def _interrupt(signum, frame):
    raise KeyboardInterrupt


def main(argv: list[str] | None = None) -> int:
    signal.signal(signal.SIGTERM, _interrupt)  # clean up nodes and processes as on Ctrl-C
    args = _parser().parse_args(argv)
    try:
        return {"sim": _sim, "paper": _paper, "sweep": _sweep, "bench": _bench, "bag": _bag,
                "config": _config}[args.command](args)
    except ValueError as error:
        print(f"rig: error: {error}", file=sys.stderr)
        return EXIT_USAGE
    except RuntimeError as error:  # the graph could not complete (GraphError)
        print(f"rig: error: {error}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("rig: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
