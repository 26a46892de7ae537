"""``bench``: the command line of the TriCoD testbench."""

from __future__ import annotations

import argparse
import json
import sys

from world.typed_config import ConfigError


def _perf(args) -> int:
    if args.what == "world":
        from bench.perf_world import format_world, perf_world

        hdvs = tuple(int(h) for h in args.hdvs.split(","))
        res = perf_world(hdvs=hdvs, steps=args.steps)
        print(json.dumps(res) if args.json else format_world(res))
        return 0
    if args.what == "levelk":
        from bench.perf_world import format_levelk, perf_levelk

        res = perf_levelk(steps=args.steps)
        print(json.dumps(res) if args.json else format_levelk(res))
        return 0
    if args.what == "protocol":
        from bench.perf_protocol import format_protocol, perf_protocol

        rows = perf_protocol(tuple(int(v) for v in args.vehicles.split(",")))
        print(json.dumps(rows) if args.json else format_protocol(rows))
        return 0
    from bench import perf

    return perf.main(args)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="bench", description="TriCoD platooning testbench")
    sub = p.add_subparsers(dest="cmd", required=True)

    pp = sub.add_parser("perf", help="benchmarks: world | levelk | loop | twin | train | protocol")
    pp.add_argument("what", choices=["world", "levelk", "loop", "twin", "train", "protocol"])
    pp.add_argument("--json", action="store_true", help="one JSON object on stdout")
    pp.add_argument("--hdvs", default="20,40,60", help="perf world: HDV counts")
    pp.add_argument("--steps", type=int, default=300, help="perf world / levelk: steps per measurement")
    pp.add_argument("--ticks", type=int, default=1000, help="perf loop: ticks")
    pp.add_argument("--projection", choices=["identity", "priority", "exhaustive"], default="identity",
                    help="perf loop: the coordinator's projection")
    pp.add_argument("--n-cavs", type=int, default=3, help="perf loop: platoon size")
    pp.add_argument("--vehicles", default="20,40,60", help="perf twin / protocol: scene sizes (vehicles + obstacles)")
    pp.add_argument("--horizons", default="15,30", help="perf twin: look-ahead steps T_n")
    pp.add_argument("--reps", type=int, default=20, help="perf twin: projections timed per row")
    pp.add_argument("--no-scaling", action="store_true", help="perf twin: skip the N = 3..10 scaling rows")
    pp.add_argument("--train-steps", type=int, default=2048, help="perf train: environment steps")
    pp.set_defaults(func=_perf)

    from bench import commands

    commands.add_commands(sub)
    return p


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except ConfigError as exc:
        print(f"bench: configuration error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("bench: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
