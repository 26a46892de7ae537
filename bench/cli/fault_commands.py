"""``bench faults campaign`` (lockstep or real time) and ``bench faults sweep``: their parsers and commands (each
importing its module when run)."""

from __future__ import annotations

from world.scenario_config import PAPER_SCENARIOS

RT_HELP = ("realtime: run every episode's processes under SCHED_RR at this priority (1-99; root), so that other load "
           "on the host waits for a tick; 0: the default scheduler (the host must then be idle)")


def executor_args(p) -> None:
    p.add_argument("--executor", choices=["process", "ray"], default="process",
                   help="where the tasks run: local worker processes, or Ray (pip install -e '.[ray]')")
    p.add_argument("--address", default=None, help="--executor ray: the cluster (HOST:PORT of its head, "
                   "ray://HOST:10001, auto); default a local Ray of --workers CPUs")


def add_faults(sub) -> None:
    """bench faults campaign."""
    fa = sub.add_parser("faults", help="fault campaigns")
    fsub = fa.add_subparsers(dest="faults_cmd", required=True)
    ca = fsub.add_parser("campaign", help="grid of network and process faults -> JSON + markdown report")
    ca.add_argument("--scenarios", default=",".join(PAPER_SCENARIOS))
    ca.add_argument("--seeds", default="0-19", help="e.g. 0-19 or 0,3,7: consecutive episodes of each case's run")
    ca.add_argument("--policy", default=None, help="the agents' policy (tricod: the shipped checkpoints); default rule "
                    "(lockstep), tricod (realtime)")
    ca.add_argument("--cases", default=None,
                    help="comma-separated case names (default: the whole grid; the baseline and, in real time, the "
                         "null pair always run)")
    ca.add_argument("--report-only", default=None, metavar="DIR",
                    help="rewrite DIR/campaign.json and .md from DIR/runs.json (no run)")
    ca.add_argument("--base-port", type=int, default=18100,
                    help="router ports from here, three apart per pooled case (two campaigns at once: apart)")
    ca.add_argument("--workers", type=int, default=None)
    ca.add_argument("--out", default=None, help="default results/faults (lockstep), results/faults/realtime (realtime)")
    ca.add_argument("--mode", choices=("lockstep", "realtime"), default="lockstep",
                    help="realtime: each faulted episode paired with the fault-free real-time episode of its seed and "
                         "a fault-free null pair, runs one at a time, resuming by rows (the cases: "
                         "bench.experiments.realtime_faults.CASES)")
    ca.add_argument("--max-steps", type=int, default=None, help="realtime: cut episodes after this many steps")
    ca.add_argument("--tables-only", action="store_true", help="realtime: write the tables from the rows there, run none")
    ca.add_argument("--rt-priority", type=int, default=0, help=RT_HELP)
    executor_args(ca)
    ca.set_defaults(func=_campaign)
    sw = fsub.add_parser("sweep", help="real time: loss x state->command delay, each cell paired with the fault-free "
                         "cell of the same seeds -> sensitivity.{json,md,png} (resumes by rows)")
    sw.add_argument("--mode", choices=("realtime",), default="realtime")
    sw.add_argument("--scenarios", default="human_interference,traffic_accident")
    sw.add_argument("--seeds", default="0-4")
    sw.add_argument("--policy", default="tricod", help="the policy of the full grid")
    sw.add_argument("--axes-policies", default="rule", help="policies run on the two axes only (comma-separated)")
    sw.add_argument("--losses", default="0,0.1,0.2,0.3,0.4,0.5", help="loss levels on the four tick topics")
    sw.add_argument("--delays", default="0,40,80,150", help="state -> command delays [ms]")
    sw.add_argument("--base-port", type=int, default=18400)
    sw.add_argument("--out", default="results/faults/realtime")
    sw.add_argument("--max-steps", type=int, default=None, help="cut episodes after this many steps (smoke tests)")
    sw.add_argument("--tables-only", action="store_true", help="write the tables from the rows there, run none")
    sw.add_argument("--rt-priority", type=int, default=0, help=RT_HELP)
    sw.set_defaults(func=_sweep)


def _campaign(args) -> int:
    if args.mode == "realtime":
        from bench.experiments import realtime_report

        args.out, args.policy = args.out or "results/faults/realtime", args.policy or "tricod"
        return realtime_report.main_campaign(args)
    from bench.experiments import campaign

    args.out, args.policy = args.out or "results/faults", args.policy or "rule"
    return campaign.main(args)


def _sweep(args) -> int:
    from bench.experiments import realtime_report

    return realtime_report.main_sweep(args)
