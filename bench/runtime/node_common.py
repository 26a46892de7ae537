"""What every bench process shares: argument parsing, signals, stats files, Rerun set-up."""

from __future__ import annotations

import argparse
import gc
import json
import logging
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

LINKS = ("direct", "routed")  # how a process reaches the others: peer links, or every message through the router
DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"  # the router every process connects to unless told otherwise


def zenoh_file(config: str | None, name: str) -> str | None:
    """The Zenoh config of process ``name``: ``config`` itself, or ``config/<name>.json5`` when ``config`` is a
    directory of per-process profiles (``bench certs``)."""
    if config and Path(config).is_dir():
        return str(Path(config) / f"{name}.json5")
    return config

log = logging.getLogger("tricod")

# Zenoh's runtimes (rx, tx, net, acc, app: eight threads) handed over to one worker thread.
LEAF_RUNTIME = "(rx: (handover: app), tx: (handover: app), net: (handover: app), acc: (handover: app), " \
               "app: (worker_threads: 1))"


def one_zenoh_thread() -> None:
    """This process's Zenoh runs on one worker thread (``LEAF_RUNTIME``) unless ``ZENOH_RUNTIME`` is set; call it
    before the process's first session.  An agent handles one message in and one out a tick: on one thread each
    wakes one Zenoh thread, not two or three, on a host whose cores a dozen processes share (``bench perf loop``,
    2 cores, every node so, alternately in the same hour: 10 CAVs p99 7.6-9.4 ms against 10.6-12.4 ms).  The
    world (eleven messages out a tick with 10 CAVs), the coordinator (eleven in) and the router keep Zenoh's
    default runtime: with the world and the coordinator on one thread too, a 10-minute real-time run with 10 CAVs
    missed 1 and 27 deadlines where the default missed none (docs/runtime.md)."""
    os.environ.setdefault("ZENOH_RUNTIME", LEAF_RUNTIME)


def realtime_problem(priority: int) -> str | None:
    """Why this host cannot run a node under ``SCHED_RR`` at ``priority`` (None: it can), tried on a
    throwaway thread."""
    if not hasattr(os, "SCHED_RR"):
        return f"--rt-priority {priority}: this platform has no SCHED_RR scheduler (Linux has)"
    top = os.sched_get_priority_max(os.SCHED_RR)
    if not 1 <= priority <= top:
        return f"--rt-priority {priority}: not in [1, {top}] (0: the default scheduler)"
    why = []

    def attempt():
        try:
            os.sched_setscheduler(0, os.SCHED_RR, os.sched_param(priority))
        except OSError as exc:
            why.append(f"--rt-priority {priority}: this host does not let the bench run under SCHED_RR "
                       f"({exc.strerror}; it needs root or CAP_SYS_NICE)")

    t = threading.Thread(target=attempt)
    t.start()
    t.join()
    return why[0] if why else None


def realtime_scheduling(priority: int, role: str) -> None:
    """Every thread of this process (those its imports started included), and every thread it starts
    afterwards (Zenoh's among them), under the round-robin real-time scheduler at ``priority`` (0: the default
    scheduler, nothing done).  Another job on the host then waits for a tick's work instead of delaying it
    (``bench perf loop``, README).  Exits with code 2 and the reason where the host does not allow it."""
    if not priority:
        return
    problem = realtime_problem(priority)
    if problem:
        print(f"{role}: {problem}", file=sys.stderr, flush=True)
        sys.exit(2)
    tasks = Path("/proc/self/task")
    for tid in [int(t.name) for t in tasks.iterdir()] if tasks.is_dir() else [0]:
        try:
            os.sched_setscheduler(tid, os.SCHED_RR, os.sched_param(priority))
        except ProcessLookupError:  # a thread that has ended since
            pass


def add_rt_priority(p: argparse.ArgumentParser) -> None:
    p.add_argument("--rt-priority", type=int, default=0,
                   help="run under the SCHED_RR real-time scheduler at this priority (1-99; 0: the default "
                        "scheduler; needs root or CAP_SYS_NICE)")


def base_parser(prog: str) -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog=prog)
    add_node_arguments(p)
    return p


DEFAULT_PLUGIN_TIMEOUT = 30.0  # [s]
PLUGIN_TIMEOUT_HELP = ("a plug-in policy's call that has not returned after this many seconds (a hang) ends its agent "
                       "with an error naming it (bench run then stops with that error)")


def add_agent_arguments(p: argparse.ArgumentParser) -> None:
    """The agent node's own options (``bench.runtime.agent_node``; ``bench agent`` takes the same)."""
    p.add_argument("--vehicle", type=int, required=True, help="CAV index (0 = platoon leader)")
    p.add_argument("--policy", default="tricod", help="tricod | rule | cruise | random | lqr | PKG.MODULE:NAME "
                   "(a plug-in: agents.interface) | the name of an installed one")
    p.add_argument("--checkpoint", default=None, help="TriCoD checkpoint (default: the shipped policy)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--plugin-timeout", type=float, default=DEFAULT_PLUGIN_TIMEOUT, help=PLUGIN_TIMEOUT_HELP)


def add_node_arguments(p: argparse.ArgumentParser) -> None:
    """What every node takes: the router, the run, recording, stats, faults, logging."""
    p.add_argument("--connect", default=DEFAULT_ENDPOINT, help="Zenoh router endpoint")
    p.add_argument("--zenoh-config", default=None, help="Zenoh config file (json5) the session starts from")
    p.add_argument("--links", default="direct", choices=LINKS,
                   help="direct: connect to the other processes (peers found through the router); routed: every "
                        "message through the router (always so with --zenoh-config)")
    p.add_argument("--run-id", required=True)
    p.add_argument("--record", default=None, help="write this process's Rerun log to this .rrd")
    p.add_argument("--recording-id", default=None)
    p.add_argument("--viewer-url", default=None, help="also stream to a Rerun viewer (gRPC url)")
    p.add_argument("--stats", default=None, help="write counters as JSON here at exit")
    p.add_argument("--faults", default=None, help="fault-injection YAML")
    p.add_argument("--log-level", default="WARNING")
    add_rt_priority(p)


def setup_logging(level: str, role: str) -> None:
    logging.basicConfig(level=getattr(logging, level.upper(), logging.WARNING),
                        format=f"%(asctime)s {role} %(levelname)s %(message)s")


class StopFlag:
    """Set on SIGTERM/SIGINT; processes poll it and shut down cleanly."""

    def __init__(self):
        self.event = threading.Event()
        for sig in (signal.SIGTERM, signal.SIGINT):
            signal.signal(sig, lambda *_: self.event.set())

    def __bool__(self) -> bool:
        return self.event.is_set()

    def wait(self, timeout: float) -> bool:
        return self.event.wait(timeout)


def source_commit() -> str:
    """The git commit of the bench's source ("unknown" outside a git checkout), "+dirty" with local changes."""
    root = Path(__file__).resolve().parents[2]  # the repository (bench/runtime/node_common.py)
    try:
        head = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True, text=True,
                              timeout=5)
        if head.returncode != 0:
            return "unknown"
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=5).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return head.stdout.strip() + ("+dirty" if dirty else "")


def write_stats(path: str | None, stats: dict) -> None:
    if not path:
        return
    tmp = Path(path + ".tmp")
    tmp.write_text(json.dumps(stats, default=float))
    os.replace(tmp, path)


def init_rerun(args, role: str, ident: str):
    """Initialise Rerun for this process (None when neither recording nor viewing)."""
    if not args.record and not args.viewer_url:
        return None
    from dashboards import rr_log  # lazy: rerun: only in a recording process

    return rr_log.RunLogger(args.recording_id or args.run_id, role, ident, args.record, args.viewer_url)


def make_faults(args, role: str, ident: str):
    if not args.faults:
        return None
    from bench.runtime.faults import (  # lazy: only with a fault plan (the CLI imports this module for its defaults)
        FaultInjector,
        load_faults,
    )

    return FaultInjector(load_faults(args.faults), seed_key=f"{args.run_id}/{role}/{ident}")


SWITCH_INTERVAL_S = 2e-4  # a thread that waits for the GIL gets it this soon (Python's default: 5 ms)


def ready(bus) -> None:
    """A node's start done: what it allocated so far moved out of the garbage collector's reach (no
    collection pause walks it mid-tick, ``gc.freeze``), then its liveliness token announced."""
    gc.collect()
    gc.freeze()
    sys.setswitchinterval(SWITCH_INTERVAL_S)
    _CPU_AT_READY[0] = time.process_time()
    bus.declare_alive()


_CPU_AT_READY = [0.0]  # this process's CPU time [s] when it got ready (its share of the run is counted from there)


def finish_node(bus, rr, counters: dict, *paths) -> None:
    """A node's last act: its counters with the bus's rejected messages and fault counts written to each of
    ``paths`` (None skipped), then the bus and the Rerun log closed."""
    from bench.runtime.faults import fault_stats  # lazy: as make_faults

    counters["rejected"] = dict(bus.rejected)
    if rr is not None:  # the Rerun logging queue's refusals (dashboards.rr_log: it never delays the caller)
        counters["log_dropped"] = rr.dropped
    counters["cpu_s"] = round(time.process_time() - _CPU_AT_READY[0], 4)  # every thread's, Zenoh's included
    counters.update(fault_stats(bus))
    for path in paths:
        if path:
            write_stats(path, counters)
    bus.close()
    if rr is not None:
        rr.close()
