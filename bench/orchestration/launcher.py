"""``bench run``: start router, world, one agent per CAV and the coordinator as OS processes.

Every child is a fresh interpreter (``subprocess``; nothing forks after Zenoh is loaded:
the launcher itself never opens a Zenoh session), gets ``PR_SET_PDEATHSIG`` so that it
dies with the launcher, and is stopped with SIGTERM then SIGKILL on success, failure and
Ctrl-C.  Each process writes its counters to a stats file and its Rerun log to a part
file; the launcher merges them into the run summary and the ``--record`` file.
"""

from __future__ import annotations

import ctypes
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
import uuid
from pathlib import Path

from bench.orchestration.process_plan import (  # noqa: F401 - agent_command re-exported
    DEFAULT_ENDPOINT,
    PY,
    agent_command,
    process_commands,
    zenoh_file,
)
from bench.orchestration.run_summary import format_summary, summarize  # noqa: F401 - format_summary re-exported
from bench.runtime.node_common import realtime_problem
from bench.runtime.run_options import RunOptions  # noqa: F401 - re-exported: run() takes it
from world.scenario_config import load_scenario_file
from world.typed_config import ConfigError


class LaunchError(RuntimeError):
    """A failed start or an unplanned exit; ``at`` is when it was detected (``time.monotonic()``), before
    the run's processes were stopped and its logs kept."""

    def __init__(self, message: str, at: float | None = None):
        super().__init__(message)
        self.at = time.monotonic() if at is None else at


def _pdeathsig():  # runs in the child between fork and exec: no Zenoh there
    try:
        ctypes.CDLL("libc.so.6").prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except Exception:
        pass


class ProcessGroup:
    def __init__(self, logdir: Path, prefixes: dict | None = None):
        self.logdir = logdir
        self.prefixes = prefixes or {}
        self.procs: dict[str, subprocess.Popen] = {}
        self.cmds: dict[str, list[str]] = {}
        self.restarting: set[str] = set()
        self.planned: set[str] = set()  # processes a fault plan killed: their exit does not stop the run

    def start(self, name: str, cmd: list[str]) -> subprocess.Popen:
        full = list(self.prefixes.get(name, [])) + list(cmd)  # e.g. ip netns exec HOST ...
        log = open(self.logdir / f"{name}.log", "w")
        env = dict(os.environ, PYTHONUNBUFFERED="1", PYGAME_HIDE_SUPPORT_PROMPT="1")
        # PR_SET_PDEATHSIG fires when the forking *thread* ends: only use it from the main thread
        main = threading.current_thread() is threading.main_thread()
        p = subprocess.Popen(full, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, env=env,
                             preexec_fn=_pdeathsig if main else None)
        log.close()
        self.procs[name], self.cmds[name] = p, cmd
        return p

    def restart(self, name: str, down_s: float = 0.0, sig=signal.SIGKILL) -> subprocess.Popen:
        """Kill a process and start it again with the same command (a process fault, not a failure)."""
        self.restarting.add(name)
        try:
            p = self.procs[name]
            if p.poll() is None:
                p.send_signal(sig)
                p.wait(10)
            time.sleep(down_s)
            return self.start(name, self.cmds[name])
        finally:
            self.restarting.discard(name)

    def kill(self, name: str, sig=signal.SIGKILL) -> None:
        """A planned fault: kill a process; the run goes on without it."""
        self.planned.add(name)
        self.procs[name].send_signal(sig)

    def check_alive(self, exclude=()) -> None:
        """Raise ``LaunchError`` naming the first process that exited unplanned (code and last log lines)."""
        for name, p in list(self.procs.items()):
            if name in exclude or name in self.planned or name in self.restarting or p.poll() is None:
                continue
            time.sleep(0.2)  # a restart may be swapping it right now
            p = self.procs[name]
            if name not in self.restarting and p.poll() is not None:
                raise LaunchError(f"{name} exited unexpectedly with code {p.returncode}:\n{self.tail(name)}")

    def tail(self, name: str, n: int = 15) -> str:
        try:
            lines = (self.logdir / f"{name}.log").read_text().strip().splitlines()
        except OSError:
            return ""
        return "\n".join(lines[-n:])

    def stop(self, name: str, sig=signal.SIGTERM, timeout: float = 5.0) -> None:
        p = self.procs.get(name)
        if p is None or p.poll() is not None:
            return
        p.send_signal(sig)
        try:
            p.wait(timeout)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait(5)

    def stop_all(self) -> None:
        """SIGTERM in waves - agents, then the coordinator and the world, then the rest, then the
        router - so that each closing process's end-of-stream message still finds its receivers."""
        names = list(self.procs)
        waves = [[n for n in names if n.startswith("agent")], [n for n in names if n in ("coordinator", "world")],
                 [n for n in names if not n.startswith("agent") and n not in ("coordinator", "world", "router")],
                 [n for n in names if n == "router"]]
        for wave in waves:
            for n in wave:
                if self.procs[n].poll() is None:
                    self.procs[n].send_signal(signal.SIGTERM)
            deadline = time.time() + 5.0
            for n in wave:
                p = self.procs[n]
                try:
                    p.wait(max(0.1, deadline - time.time()))
                except subprocess.TimeoutExpired:
                    p.kill()
                    p.wait(5)

    def pids(self) -> list[int]:
        return [p.pid for p in self.procs.values()]


def _port_open(endpoint: str) -> bool:
    try:
        proto, rest = endpoint.split("/", 1)
        host, port = rest.rsplit(":", 1)
    except ValueError:
        raise ConfigError(f"endpoint {endpoint!r} is not of the form tcp/HOST:PORT") from None
    if proto not in ("tcp", "tls"):  # TLS runs over TCP: its port answers a plain connect
        return True
    try:
        with socket.create_connection((host, int(port)), timeout=0.2):
            return True
    except OSError:
        return False


def validate(opts: RunOptions) -> None:
    """Everything that can be checked before a process starts."""
    ov = {}
    if opts.density is not None:
        ov["density"] = opts.density
    if opts.n_cavs is not None:
        ov["n_cavs"] = opts.n_cavs
    sf = load_scenario_file(opts.scenario, ov)
    if opts.variant is not None:
        sf.variant(opts.variant)
    if opts.mode not in ("lockstep", "realtime"):
        raise ConfigError(f"--mode {opts.mode!r}: choose lockstep or realtime")
    if opts.episodes < 1:
        raise ConfigError(f"--episodes {opts.episodes}: must be at least 1")
    if opts.rt_priority:
        problem = realtime_problem(opts.rt_priority)
        if problem:
            raise ConfigError(problem)
    from agents.plugins import is_plugin, load_plugin, load_policy  # lazy: checks of the options, only on a run

    if is_plugin(opts.policy):
        load_policy(opts.policy)  # here, so that a plug-in that cannot load fails before anything starts
    if is_plugin(opts.projection, "projection"):
        load_plugin(opts.projection, "projection")
    if opts.policy == "tricod":
        from agents.checkpoints import (  # lazy: only for tricod
            check_checkpoint_file,
            resolve_checkpoint,
        )

        check_checkpoint_file(resolve_checkpoint(opts.checkpoint, opts.scenario))
    if opts.faults:
        from bench.runtime.faults import load_faults  # lazy: only with a fault plan

        load_faults(opts.faults)
    n = sf.variants[sorted(sf.variants)[0]].n_cavs
    for a in opts.external_agents:
        if not 0 <= a < n:
            raise ConfigError(f"--external-agents: vehicle {a} not in [0, {n - 1}]")
    _port_open(opts.endpoint)
    if opts.router not in ("internal", "external"):
        raise ConfigError(f"--router {opts.router!r}: choose internal or external")
    if opts.zenoh_config:
        from bench.runtime.bus import (  # lazy: zenoh only to read a config file: the launcher opens no session
            load_zenoh_file,  # zenoh only to check the file; the launcher opens no session
        )

        names = (["router"] if opts.router == "internal" else []) + ["world", "coordinator"] + \
            [f"agent{v}" for v in range(n) if v not in opts.external_agents]
        for f in dict.fromkeys(zenoh_file(opts.zenoh_config, name) for name in names):
            try:
                load_zenoh_file(f)
            except ValueError as exc:
                raise ConfigError(str(exc)) from None


def n_cavs_of(opts: RunOptions) -> int:
    ov = {"n_cavs": opts.n_cavs} if opts.n_cavs is not None else {}
    sf = load_scenario_file(opts.scenario, ov)
    return sf.variants[sorted(sf.variants)[0]].n_cavs


class RunInterrupted(Exception):
    """SIGINT/SIGTERM stopped the run: ``summary`` holds what it did (``interrupted``, the recording)."""

    def __init__(self, summary: dict, signum: int):
        super().__init__(f"interrupted by {signal.Signals(signum).name}")
        self.summary, self.signum = summary, signum


class _Signal(BaseException):
    def __init__(self, signum: int):
        self.signum = signum


def _raise_signal(signum, _frame):
    for s in (signal.SIGINT, signal.SIGTERM):  # the shutdown itself is not interrupted again
        signal.signal(s, signal.SIG_IGN)
    raise _Signal(signum)


def run(opts: RunOptions, on_started=None) -> dict:
    """Run the distributed bench; returns the summary. ``on_started(group)`` is called once all started.

    On SIGINT/SIGTERM (main thread) the run stops in order, its recording is merged and
    ``RunInterrupted`` carries the partial summary.  The work directory (logs, stats, Rerun parts)
    is ``opts.workdir`` (kept), else a temporary one removed at the end; a failed run's logs are
    kept in ``runs/<run_id>/`` and the error names it."""
    t_launch = time.time()
    validate(opts)
    n = n_cavs_of(opts)
    run_id = opts.run_id or uuid.uuid4().hex[:8]
    work = Path(opts.workdir) if opts.workdir else Path(tempfile.mkdtemp(prefix=f"tricod-{run_id}-"))
    (work / "rrd").mkdir(parents=True, exist_ok=True)
    group = ProcessGroup(work, opts.exec_prefix)
    main = threading.current_thread() is threading.main_thread()
    old = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)} if main else {}
    for s in old:
        signal.signal(s, _raise_signal)
    interrupted = None
    try:
        _start_and_wait(opts, run_id, n, work, group, on_started)
    except _Signal as sig:
        interrupted = sig.signum
    except Exception as exc:  # a failed start or child, or an on_started hook's error: logs kept, temp removed
        group.stop_all()
        logs = _keep_logs(work, run_id, opts)
        if not opts.workdir:
            shutil.rmtree(work, ignore_errors=True)
        if isinstance(exc, LaunchError):
            raise LaunchError(f"{exc}\n(logs: {logs})", at=exc.at) from None
        raise
    finally:
        group.stop_all()
        for s, h in old.items():
            signal.signal(s, h)
    try:
        summary = summarize(work, n)
        summary["run_id"] = run_id
        first = summary.pop("first_state_time", None)
        summary["startup_s"] = round(first - t_launch, 2) if first else None  # launch -> first world state
        summary["logs"] = str(work) if opts.workdir else None
        if interrupted is not None:
            done = len(summary["per_episode"])
            summary["interrupted"] = signal.Signals(interrupted).name
            summary["episodes_completed"] = done
            summary["interrupted_episode"] = done if done < opts.episodes else None
        if opts.record:
            summary["record"] = merge_recording(work / "rrd", Path(opts.record))
    finally:
        if not opts.workdir:
            shutil.rmtree(work, ignore_errors=True)
    if interrupted is not None:
        raise RunInterrupted(summary, interrupted)
    return summary


def _keep_logs(work: Path, run_id: str, opts: RunOptions) -> str:
    """Where a failed run's logs stay: its --workdir, else ``runs/<run_id>/`` (copied from the temp dir)."""
    if opts.workdir:
        return str(work)
    dest = Path("runs") / run_id
    shutil.copytree(work, dest, dirs_exist_ok=True, ignore=shutil.ignore_patterns("*.rrd"))
    return str(dest)


def _start_and_wait(opts: RunOptions, run_id: str, n: int, work: Path, group: ProcessGroup, on_started) -> None:
    def router_up() -> bool:
        if not opts.probe_prefix:
            return _port_open(opts.endpoint)
        probe = "import socket,sys; h,p=sys.argv[1].rsplit(':',1); socket.create_connection((h,int(p)),0.3)"
        res = subprocess.run(list(opts.probe_prefix) + [PY, "-c", probe, opts.endpoint.split("/", 1)[1]],
                             capture_output=True)
        return res.returncode == 0

    if opts.router == "internal" and not opts.exec_prefix and _port_open(opts.endpoint) and \
            opts.endpoint.startswith(("tcp/", "tls/")):
        raise LaunchError(f"endpoint {opts.endpoint} is already in use; pick another with --endpoint")
    viewer_url = _start_viewer(group, opts.viewer_memory) if opts.viewer else None
    cmds = process_commands(opts, run_id, n, work, PY, viewer_url)
    if "router" in cmds:
        group.start("router", cmds["router"])
    t0, own = time.time(), "router" in cmds
    while not router_up():
        if own and group.procs["router"].poll() is not None:
            raise LaunchError(f"router failed to start:\n{group.tail('router')}")
        if own and time.time() - t0 > 15:
            raise LaunchError(f"router did not open {opts.endpoint} within 15 s:\n{group.tail('router')}")
        if not own and time.time() - t0 > 2:
            raise LaunchError(f"--router external: no router answers at {opts.endpoint}; start it first "
                              f"(e.g. zenohd -l {opts.endpoint} or python -m bench.runtime.router --listen {opts.endpoint})")
        time.sleep(0.05)
    print(f"bench: router at {opts.endpoint}, run id {run_id}; watch tricod/{run_id}/**", file=sys.stderr)
    for name, cmd in cmds.items():
        if name != "router":
            group.start(name, cmd)
    for v in opts.external_agents:
        print(f"bench: waiting for external agent {v}: bench agent --vehicle {v} --connect {opts.endpoint} "
              f"--run-id {run_id} --policy {opts.policy}", file=sys.stderr)
    if on_started is not None:
        on_started(group, run_id)
    wp = group.procs["world"]
    while wp.poll() is None:
        group.check_alive(exclude=("world", "viewer"))
        time.sleep(0.1)
    if wp.returncode != 0:
        raise LaunchError(f"world server exited with code {wp.returncode}:\n{group.tail('world')}")


def _start_viewer(group: ProcessGroup, memory_limit: str = "25%") -> str:
    rerun_bin = shutil.which("rerun", path=str(Path(PY).parent)) or shutil.which("rerun")
    if rerun_bin is None:
        raise LaunchError("--viewer: the rerun viewer binary was not found")
    native = bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    cmd = [rerun_bin, "--port", "9876", "--memory-limit", memory_limit] + \
        ([] if native else ["--serve-web", "--web-viewer-port", "9090"])
    group.start("viewer", cmd)
    time.sleep(1.0)
    if not native:
        print("bench: web viewer at http://127.0.0.1:9090/?url=rerun%2Bhttp://127.0.0.1:9876/proxy",
              file=sys.stderr)
    return "rerun+http://127.0.0.1:9876/proxy"


def merge_recording(parts: Path, out: Path) -> str:
    files = sorted(str(p) for p in parts.glob("*.rrd") if p.stat().st_size > 0)
    if not files:
        raise LaunchError("no Rerun parts were written")
    out.parent.mkdir(parents=True, exist_ok=True)
    rerun_bin = shutil.which("rerun", path=str(Path(PY).parent)) or shutil.which("rerun")
    res = subprocess.run([rerun_bin, "rrd", "merge", *files, "-o", str(out)], capture_output=True, text=True,
                         timeout=120)
    if res.returncode != 0:
        raise LaunchError(f"merging the recording failed: {res.stderr.strip()[-500:]}")
    return str(out)


