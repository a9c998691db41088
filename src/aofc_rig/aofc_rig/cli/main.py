"""The `rig` command: what each subcommand does (its arguments: aofc_rig.cli.arguments)."""
from __future__ import annotations

import argparse
import json
import os
import signal
import sys
from contextlib import ExitStack, contextmanager

from aofc_rig.cli.arguments import EXIT_USAGE, OPERATOR_COMMANDS, operator_parser, parser
from aofc_rig.cli.reach import reach
from aofc_rig.graph.layouts import DEFAULT_LAYOUT


def _scheduling(args: argparse.Namespace, realtime: bool = True):
    """The loop's node processes' scheduling asked for (--rt-priority, --scheduling), or None for
    the default; ValueError naming a key or value SchedulingOptions does not take."""
    if args.rt_priority is None and not args.scheduling:
        return None
    from aofc_rig.graph.layouts import LOOP_PRIORITY
    from rig_common.node import SchedulingOptions

    fields = dict(args.scheduling)
    known = [f for f in SchedulingOptions.__dataclass_fields__ if f != "rt_priority"]
    unknown = sorted(set(fields) - set(known))
    if unknown:
        raise ValueError(f"--scheduling: unknown keys {unknown}; the keys are {', '.join(known)}")
    for key, value in fields.items():  # YAML reads cpus=1 as a number; a text field takes the text
        if isinstance(SchedulingOptions.__dataclass_fields__[key].default, str) and not isinstance(value, str):
            fields[key] = str(value)
    fields["rt_priority"] = args.rt_priority if args.rt_priority is not None else (LOOP_PRIORITY if realtime else 0)
    return SchedulingOptions(**fields)


@contextmanager
def _live(args: argparse.Namespace, sim_time: bool, controller: str | None = None):
    """With ``--live``, the Foxglove bridge for the length of the block (aofc_rig.graph.bridge), on the
    graph's simulated time when ``sim_time`` (lockstep, a bag played with its clock); for a hosted
    ``controller``, its layout written to the temp folder, as rig_live_<controller>.json."""
    if args.live is None:
        yield
        return
    from aofc_rig.graph import bridge as live

    layout_file = None
    if controller is not None:
        import tempfile
        from pathlib import Path

        from aofc_rig import configs

        safe = controller.replace(":", "_").replace(".", "_")
        layout_file = configs.write_layout("/", Path(tempfile.gettempdir()) / f"rig_live_{safe}.json", controller)
    with live.bridge(args.live, live.viewer_parameters(sim_time)) as bridge:
        print(live.connect_text(bridge.url, layout_file), file=sys.stderr, flush=True)
        yield


def _sim(args: argparse.Namespace) -> int:
    from aofc_rig import sim

    graph_only = [flag for flag, given in (("--processes", args.processes), ("--record", args.record is not None),
                                           ("--fault-topic", args.fault_topic is not None),
                                           ("--live", args.live is not None),
                                           ("--real-time-factor", args.real_time_factor > 0)) if given]
    if args.headless and graph_only:
        print(f"rig sim: error: {' and '.join(graph_only)} need{'s' if len(graph_only) == 1 else ''} the graph; "
              "drop --headless", file=sys.stderr)
        return EXIT_USAGE
    if args.layout is not None and not args.processes:
        print("rig sim: error: --layout arranges the node processes: it needs --processes", file=sys.stderr)
        return EXIT_USAGE
    from aofc_experiments.readings import preset

    mode = "headless" if args.headless else args.mode
    from aofc_experiments.scenarios import with_controller

    scenario = with_controller(preset(args.reading).scenario(args.scenario), args.controller)
    if args.set_at:
        from aofc_rig.graph.plan import with_changes

        if mode == "realtime":
            raise ValueError("--set-at needs simulated time (--headless or --mode lockstep); in realtime, "
                             "rig param set while the run goes")
        scenario = with_changes(scenario, args.set_at)
    if args.real_time_factor and mode == "realtime":
        from aofc_rig.graph.plan import PACE_NEEDS_LOCKSTEP

        raise ValueError(PACE_NEEDS_LOCKSTEP)
    fault = None
    if args.fault_topic is not None:
        from aofc_rig.graph.run import Fault
        from pendulum_sim.link import LinkParams

        fault = Fault(args.fault_topic, LinkParams(args.drop, args.delay_ms, args.jitter_ms, args.fault_after,
                                                   args.fault_seed))
    scheduling = _scheduling(args, mode == "realtime")
    if mode != "headless":
        if scenario.nominal:
            raise ValueError("the nominal scenario has no rig to run a graph on: use --headless")
        reach(args)
    from rig_common.machine import keep_awake

    hosted = None if scenario.hosted is None else scenario.hosted.name
    with _live(args, mode == "lockstep", hosted), keep_awake(args.keep_awake and mode == "realtime"):
        traj, report = sim.evaluate(scenario, args.duration, mode, args.processes, args.record, fault=fault,
                                           scheduling=scheduling,
                                           layout=args.layout or DEFAULT_LAYOUT,
                                           observer_priority=args.observer_priority, storage=_storage(args),
                                           real_time_factor=args.real_time_factor)
    from aofc_experiments.report import json_safe, text as report_text

    if args.json:
        print(json.dumps(json_safe(report)))
    else:
        print(report_text(report))
    behind = sim.fell_behind(report)
    if behind is not None:
        print(f"rig sim: warning: {behind}", file=sys.stderr)
    if args.plot is not None:
        from aofc_experiments import plots

        print(f"plot: {plots.outputs(traj, args.plot).resolve()}", file=sys.stderr if args.json else sys.stdout)
    return 0


def _paper(args: argparse.Namespace) -> int:
    from aofc_experiments.readings import preset
    from aofc_rig import paper

    result = paper.run(args.out, args.scenario, args.headless, args.duration,
                       on_start=(lambda: None) if args.headless else (lambda: reach(args)),
                       reading=preset(args.reading), controller=args.controller)
    print(paper.table(result.reports))
    print(f"metrics: {(result.out / 'metrics.json').resolve()}")
    print(f"figures: {result.out.resolve()} ({len(result.figures)} PNG files)")
    logs, bags = result.out / paper.LOGS, result.out / "bags"
    if logs.is_dir():
        print(f"logs:    {logs.resolve()} (the nodes' log lines)")
    if bags.is_dir():
        size = sum(f.stat().st_size for f in bags.rglob("*") if f.is_file())
        print(f"bags:    {bags.resolve()} ({sum(1 for b in bags.iterdir() if b.is_dir())} bags, "
              f"{size / 1e6:.0f} MB; delete the folder when done)")
    return 0


def _sweep(args: argparse.Namespace) -> int:
    import time

    from aofc_experiments import sweep

    start = time.perf_counter()
    rows = sweep.run(args.runs, args.seed, args.duration, args.workers, args.scheduler, tuple(args.controller))
    wall = time.perf_counter() - start
    text, png = sweep.write(rows, args.out, args.seed)
    print(text)
    print(f"{len(rows)} runs of {args.duration:g} s in {wall:.1f} s; table: {(args.out / 'sweep.md').resolve()}, "
          f"plot: {png.resolve()}")
    return 0


def _study(args: argparse.Namespace) -> int:
    import time

    from aofc_experiments import study

    start = time.perf_counter()
    document = study.run(args.budget, args.seed, args.workers, args.scheduler, space=args.space)
    wall = time.perf_counter() - start
    _, figures = study.write(document, args.out)
    print(study.claims_summary(document))
    readings = len(document["readings"]) + 1
    drawn, scanned, refined = study.tally(document)
    print(f"{readings} readings (the default and {drawn} drawn"
          + (f", {scanned} scanned" if scanned else "") + (f", {refined} refined" if refined else "")
          + f") in {wall:.1f} s, "
          f"{60 * readings / wall:.0f} per minute; table: {(args.out / 'study.md').resolve()}, "
          f"figures: {', '.join(str(f.resolve()) for f in figures)}")
    return 0


def _storage(args: argparse.Namespace) -> dict[str, object]:
    """The recorder's storage parameters from the storage flags (arguments._storage)."""
    return {"storage_preset_profile": args.storage_preset_profile, "max_bag_size": args.max_bag_size,
            "max_bag_duration": args.max_bag_duration}


@contextmanager
def _bag_progress():
    """A bar over each pass through a bag's messages (on a terminal): `rig bag info`'s check, export's."""
    from tqdm import tqdm

    from rig_bag import reader

    with tqdm(unit="msg", unit_scale=True, leave=False, disable=None) as bar:
        def show(done: int, total: int) -> None:
            if done < bar.n or bar.total != total:  # the next pass
                bar.reset(total=total)
            bar.update(done - bar.n)
        with reader.reporting(show):
            yield


def _bag(args: argparse.Namespace) -> int:
    if args.bag_command in ("info", "export"):
        with _bag_progress():
            return _bag_command(args)
    return _bag_command(args)


def _bag_command(args: argparse.Namespace) -> int:
    from rig_bag import baginfo, reader

    if getattr(args, "bag", None) is not None:
        present, missing = reader.bag_files(args.bag)
        if missing:
            print(f"rig bag: {', '.join(str(f) for f in missing)} listed in metadata.yaml but missing: "
                  f"reading the other {len(present)} file(s)", file=sys.stderr)
    if args.bag_command == "record":
        from aofc_rig import bag_record

        names, out = bag_record.topic_names(args.topics, args.all), bag_record.new_folder(args.output)
        reach(args)
        return bag_record.record(out, names, _storage(args), args.priority, args.use_sim_time)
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
        with ExitStack() as stack:
            def start() -> None:  # once the bag is found good: the graph's reach, then any bridge, which inherits it
                reach(args)
                stack.enter_context(_live(args, options.clock))
            count = player.play(args.bag, options, on_start=start)
        print(f"published {count} messages")
    elif args.bag_command == "replay-controller":
        from aofc_rig import replay

        # not verified: the replay reads every chunk and checks its CRC; a verifying pass would read the bag twice
        info = reader.read_info(args.bag, verify=False)
        result = replay.replay(info, replay.replay_params(info, args.params, args.controller))
        code = _replay_status(result)
        if not args.json and code == EXIT_USAGE:
            raise reader.BagError(f"{args.bag}: {replay.text(result)}")
        print(json.dumps(result) if args.json else replay.text(result))
        return code
    elif args.bag_command == "export":
        _export(args, reader.read_info(args.bag))
    return 0


def _export(args: argparse.Namespace, info) -> None:
    from aofc_rig import export

    if args.trajectory:
        if args.topics:
            raise ValueError("--trajectory exports the loop's topics as one table: give it no --topics")
        path, rows, assumed = export.export_trajectory(info, args.out, args.format)
        if assumed:
            print(f"rig bag export: the bag records no parameters of {', '.join(assumed)}: their defaults assumed",
                  file=sys.stderr)
        print(f"wrote {path} ({rows} samples)")
        return
    written = export.export_tables(info, args.out, args.topics, args.format)
    for name, (path, rows) in written.items():
        print(f"{name}: {rows} rows, {path}")


def _replay_status(result: dict[str, object]) -> int:
    """0: identical commands; 1: they differ; EXIT_USAGE: the bag does not start at the controller's
    initial state, so the comparison says nothing about the controller."""
    if result["starts_at_initial_state"] is False:
        return EXIT_USAGE
    return 0 if result["identical"] else 1


def _bench(args: argparse.Namespace) -> int:
    from aofc_experiments.report import json_safe
    from aofc_rig.bench import lockstep as bench
    from aofc_rig.cli.arguments import BENCH_REALTIME_S

    if args.scenario == "nominal":
        raise ValueError("the nominal scenario has no rig to run a graph on; choose another --scenario")
    if args.plot is not None and not args.live:
        raise ValueError("--plot draws the live view's plots: it needs --live")
    if args.live + args.soak + args.tune > 1:
        raise ValueError("--live, --soak and --tune each run the bench's one part: give one of them")
    if args.record is not None and not args.soak:
        raise ValueError("--record keeps the soak's bag: it needs --soak")
    if args.controller != "aofc" and (args.live or args.soak or args.tune):
        raise ValueError("--controller is for the bench's headless, lockstep and realtime figures; --live, --soak "
                         "and --tune measure the paper's controller")
    from aofc_experiments.scenarios import get, with_controller

    with_controller(get(args.scenario), args.controller)  # an unknown name: refused before anything runs
    scheduling = _scheduling(args)
    reach(args)
    if args.live:
        from aofc_rig.bench import live as bench_live

        result = bench_live.run(args.scenario, args.duration or 20.0, scheduling, args.plot)
        print(json.dumps(json_safe(result)) if args.json else bench_live.text(result))
        return 0
    if args.tune:
        from aofc_rig.bench import tune as bench_tune

        result = bench_tune.run(args.scenario, args.duration or BENCH_REALTIME_S, tuple(args.layout), scheduling,
                                args.observer_priority)
        print(json.dumps(json_safe(result)) if args.json else bench_tune.text(result))
        return 0
    if args.soak:
        from aofc_rig.bench import realtime as bench_realtime

        result = bench_realtime.soak(args.scenario, args.duration or 600.0, scheduling, args.layout[0], args.record)
        print(json.dumps(json_safe(result)) if args.json else bench_realtime.soak_text(result))
        return 0 if result["passed"] else 1
    result = bench.run(args.scenario, args.duration or BENCH_REALTIME_S, args.lockstep_duration, args.graph,
                       scheduling, tuple(args.layout), args.repeat, args.load, args.observer_priority,
                       args.keep_awake, args.controller)
    print(json.dumps(json_safe(result)) if args.json else bench.text(result))
    return 0


def _config(args: argparse.Namespace) -> int:
    from aofc_rig import configs

    if args.controller is not None and args.layout_ns is None:
        raise ValueError("--controller picks the layout's controller: it needs --layout-ns NS OUT")
    if args.layout_ns is not None or args.out is not None:
        if args.layout_ns is None or args.out is None or args.check:
            raise ValueError("--layout-ns NS OUT writes one layout: give both, without --check")
        print(f"wrote {configs.write_layout(args.layout_ns, args.out, args.controller)}")
        return 0
    return configs.command(args.check)


def _compare(args: argparse.Namespace) -> int:
    from aofc_rig import compare

    if args.lockstep:
        reach(args)
    result = compare.run(args.out, args.controllers, args.scenario or compare.SCENARIOS, args.duration, args.lockstep)
    print(compare.table(result.reports))
    print(f"table: {(result.out / 'compare.md').resolve()}")
    print(f"figures: {result.out.resolve()} ({len(result.figures)} PNG files)")
    return 0


def _controller(args: argparse.Namespace) -> int:
    from rig_controllers import registry

    if args.controller_command == "new":
        from rig_controllers import template

        root = template.write(args.name, args.folder)
        print(f"wrote {root}: pip install -e {root} (or colcon build), then rig sim --controller {args.name}")
        return 0

    for name in registry.names():
        cls = registry.find(name)
        where = f"{cls.__module__}:{cls.__name__}"
        print(f"{name:<8} {where:<32} internals: {', '.join(cls.INTERNALS) or '-'}")
    return 0


def _operate(args: argparse.Namespace) -> int:
    from aofc_rig.cli import operate as operate_cli

    return operate_cli.run(args)


def _interrupt(signum, frame):
    raise KeyboardInterrupt


def _command(argv: list[str] | None) -> int:
    signal.signal(signal.SIGTERM, _interrupt)  # clean up nodes and processes as on Ctrl-C
    words = sys.argv[1:] if argv is None else argv
    args = (operator_parser() if words[:1] and words[0] in OPERATOR_COMMANDS else parser()).parse_args(argv)
    try:
        return {"sim": _sim, "paper": _paper, "sweep": _sweep, "study": _study, "bench": _bench, "bag": _bag,
                "config": _config, "controller": _controller, "compare": _compare,
                "topic": _operate, "node": _operate, "param": _operate,
                "diag": _operate, "daemon": _operate}[args.command](args)
    except ValueError as error:
        print(f"rig: error: {error}", file=sys.stderr)
        return EXIT_USAGE
    except RuntimeError as error:  # the graph could not complete (GraphError)
        print(f"rig: error: {error}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("rig: interrupted", file=sys.stderr)
        return 130


EXIT_CLOSED_PIPE = 128 + signal.SIGPIPE
"""What a shell reports for a writer killed by SIGPIPE (`rig ... | head`)."""


def main(argv: list[str] | None = None) -> int:
    """Run one `rig` subcommand; its exit status. A reader that closes stdout early ends it
    quietly with EXIT_CLOSED_PIPE (the recipe of Python's signal module documentation)."""
    try:
        try:
            return _command(argv)
        finally:
            sys.stdout.flush()  # a closed pipe shows here, not in the interpreter's exit
    except BrokenPipeError:
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # nothing more to flush at exit
        return EXIT_CLOSED_PIPE


if __name__ == "__main__":
    sys.exit(main())
