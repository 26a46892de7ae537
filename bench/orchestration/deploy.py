"""``bench deploy configs/deploy/<topology>.yaml``: every process on its own emulated host.

Each host is a Linux network namespace with one veth to a bridge in a "switch"
namespace; Zenoh runs over TCP between the hosts' addresses.  A partition takes a host's
link down and up again mid-run.  A host's ``link_profile`` (``configs/links/<name>.yaml``) shapes its
interface with the profile's packet-level part (``host:``: a tc token bucket for the rate, nftables for
random packet loss on the way out) and gives the processes on it the profile's message-level rules
(delay, jitter, burst loss; ``bench.runtime.link_model``).  Everything made (namespaces, hence their links) is
removed on success, on failure and on Ctrl-C.  Needs root; ``bench validate FILE``
checks a topology without touching the system.
"""

from __future__ import annotations

import ipaddress
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
import uuid
from pathlib import Path
from typing import Literal

from bench.orchestration.launcher import (
    LaunchError,
    RunInterrupted,
    RunOptions,
    format_summary,
    n_cavs_of,
    run,
)
from bench.runtime.faults import HostLink, fault_file, load_faults
from world.typed_config import Config, ConfigError, Range, load, read_yaml


class Host(Config):
    name: str
    address: str
    roles: tuple[str, ...]
    link_profile: str | None = None  # a configs/links/ name or a fault plan file: this host's radio


class Partition(Config):
    host: str
    at_s: Range(float, 0.0, 3600.0) = 5.0  # after the first tick [s]
    duration_s: Range(float, 0.0, 3600.0) = 2.0


class RunSpec(Config):
    scenario: str = "traffic_accident"
    variant: str | None = None
    policy: str = "rule"
    episodes: Range(int, 1, 10000) = 1
    max_steps: int | None = None
    seed: int = 0
    mode: Literal["lockstep", "realtime"] = "lockstep"
    faults: str | None = None
    retransmit: Range(float, 0.001, 10.0) = 0.25


class Topology(Config):
    name: str
    subnet: str = "10.77.0.0/24"
    port: Range(int, 1, 65535) = 7447
    hosts: tuple[Host, ...] = ()
    run: RunSpec = RunSpec()
    partitions: tuple[Partition, ...] = ()

    def validate(self) -> None:
        try:
            net = ipaddress.ip_network(self.subnet)
        except ValueError:
            raise ConfigError(f"key 'subnet': {self.subnet!r} is not a network") from None
        names, addrs, roles = set(), set(), []
        for h in self.hosts:
            if h.name in names:
                raise ConfigError(f"key 'hosts': host name {h.name!r} used twice")
            names.add(h.name)
            try:
                a = ipaddress.ip_address(h.address)
            except ValueError:
                raise ConfigError(f"key 'hosts.{h.name}.address': {h.address!r} is not an address") from None
            if a not in net or a in (net.network_address, net.broadcast_address):
                raise ConfigError(f"key 'hosts.{h.name}.address': {h.address} is not a host of {self.subnet}")
            if h.address in addrs:
                raise ConfigError(f"key 'hosts.{h.name}.address': {h.address} used twice")
            addrs.add(h.address)
            roles += list(h.roles)
        for r in roles:
            if r not in ("router", "world", "coordinator") and not (r.startswith("agent") and r[5:].isdigit()):
                raise ConfigError(f"key 'hosts': unknown role {r!r} (router, world, coordinator, agent<i>)")
        for need in ("router", "world", "coordinator"):
            if roles.count(need) != 1:
                raise ConfigError(f"key 'hosts': role {need!r} must be on exactly one host, found {roles.count(need)}")
        if len(roles) != len(set(roles)):
            raise ConfigError(f"key 'hosts': a role is placed twice: {sorted(roles)}")
        for p in self.partitions:
            if p.host not in names:
                raise ConfigError(f"key 'partitions': unknown host {p.host!r}")
        for h in self.hosts:
            if h.link_profile is not None:
                try:
                    load_faults(h.link_profile)
                except (ConfigError, OSError) as exc:
                    raise ConfigError(f"key 'hosts.{h.name}.link_profile': {exc}") from None

    def host_of(self, role: str) -> Host:
        return next(h for h in self.hosts if role in h.roles)


def load_topology(path: str | Path) -> Topology:
    p = Path(path)
    topo = load(Topology, read_yaml(p), source=p)

    n = n_cavs_of(RunOptions(scenario=topo.run.scenario))
    agents = sorted(r for h in topo.hosts for r in h.roles if r.startswith("agent"))
    want = [f"agent{i}" for i in range(n)]
    if sorted(agents, key=lambda r: int(r[5:])) != want:
        raise ConfigError(f"{p}: key 'hosts': the scenario has {n} CAVs; place exactly {want}, found {agents}")
    return topo


def deploy_options(topo: Topology, exec_prefix: dict | None = None, probe_prefix: list | None = None):
    """The ``RunOptions`` of a topology's run: the router at its host's address (namespaces and compose)."""

    r = topo.run
    return RunOptions(scenario=r.scenario, variant=r.variant, policy=r.policy, episodes=r.episodes,
                      max_steps=r.max_steps, seed=r.seed, mode=r.mode, faults=r.faults, retransmit=r.retransmit,
                      endpoint=f"tcp/{topo.host_of('router').address}:{topo.port}",
                      exec_prefix=exec_prefix or {}, probe_prefix=probe_prefix or [])


def _ip(*args: str) -> None:
    _run(["ip", *args])


def _run(cmd: list[str], stdin: str | None = None) -> None:
    res = subprocess.run(cmd, capture_output=True, text=True, input=stdin)
    if res.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)}: {res.stderr.strip()}")


NFT_TABLE = "tricod_link"  # the nftables table a link profile's packet loss lives in (per namespace)


class Network:
    """The namespaces, bridge and links of one deployment; ``teardown`` removes all of them."""

    def __init__(self, topo: Topology):
        self.topo = topo
        self.tag = uuid.uuid4().hex[:4]
        self.switch = f"tc{self.tag}-sw"
        self.ns = {h.name: f"tc{self.tag}-{i}" for i, h in enumerate(topo.hosts)}
        self.port = {h.name: f"vs{self.tag}{i}" for i, h in enumerate(topo.hosts)}
        self.made: list[str] = []

    def setup(self) -> None:
        plen = ipaddress.ip_network(self.topo.subnet).prefixlen
        _ip("netns", "add", self.switch)
        self.made.append(self.switch)
        _ip("-n", self.switch, "link", "add", "br0", "type", "bridge")
        _ip("-n", self.switch, "link", "set", "br0", "up")
        for i, h in enumerate(self.topo.hosts):
            ns, vs, vh = self.ns[h.name], self.port[h.name], f"vh{self.tag}{i}"
            _ip("netns", "add", ns)
            self.made.append(ns)
            _ip("link", "add", vh, "type", "veth", "peer", "name", vs)
            _ip("link", "set", vh, "netns", ns)
            _ip("link", "set", vs, "netns", self.switch)
            _ip("-n", ns, "link", "set", vh, "name", "eth0")
            _ip("-n", ns, "addr", "add", f"{h.address}/{plen}", "dev", "eth0")
            _ip("-n", ns, "link", "set", "eth0", "up")
            _ip("-n", ns, "link", "set", "lo", "up")
            _ip("-n", self.switch, "link", "set", vs, "master", "br0")
            _ip("-n", self.switch, "link", "set", vs, "up")

    def shape(self, host: str, link: HostLink) -> None:
        """``link``'s rate (tc tbf) and packet loss (nftables, every packet out of the host) on ``host``'s eth0."""
        ns = self.ns[host]
        if link.rate_kbit > 0:
            _run(["ip", "netns", "exec", ns, "tc", "qdisc", "add", "dev", "eth0", "root", "tbf", "rate",
                  f"{link.rate_kbit:g}kbit", "burst", "32kbit", "latency", "400ms"])
        if link.loss > 0:
            if shutil.which("nft") is None:
                raise RuntimeError("a link profile's packet loss needs nftables: apt-get install -y nftables")
            rules = (f"table inet {NFT_TABLE} {{\n chain out {{\n  type filter hook output priority 0; policy accept;\n"
                     f"  numgen random mod 10000 < {int(round(link.loss * 10000))} drop\n }}\n}}\n")
            _run(["ip", "netns", "exec", ns, "nft", "-f", "-"], stdin=rules)

    def unshape(self, host: str) -> None:
        ns = self.ns[host]
        subprocess.run(["ip", "netns", "exec", ns, "tc", "qdisc", "del", "dev", "eth0", "root"], capture_output=True)
        if shutil.which("nft"):
            subprocess.run(["ip", "netns", "exec", ns, "nft", "delete", "table", "inet", NFT_TABLE], capture_output=True)

    def link(self, host: str, up: bool) -> None:
        _ip("-n", self.switch, "link", "set", self.port[host], "up" if up else "down")

    def prefix(self, host: str) -> list[str]:
        return ["ip", "netns", "exec", self.ns[host]]

    def teardown(self) -> None:
        for ns in reversed(self.made):
            subprocess.run(["ip", "netns", "del", ns], capture_output=True)
        self.made.clear()


def leftovers(tag_prefix: str = "tc") -> list[str]:
    out = subprocess.run(["ip", "netns", "list"], capture_output=True, text=True).stdout.split()
    return [n for n in out if n.startswith(tag_prefix) and "-" in n]


def deploy(path: str | Path) -> dict:
    topo = load_topology(path)
    if os.geteuid() != 0:
        raise PermissionError("bench deploy needs root to create network namespaces (run it as root or with sudo)")

    net = Network(topo)
    old = {s: signal.getsignal(s) for s in (signal.SIGTERM,)}

    def on_term(*_):
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, on_term)
    events: list[str] = []
    try:
        net.setup()
        prefixes = {role: net.prefix(h.name) for h in topo.hosts for role in h.roles}
        opts = deploy_options(topo, prefixes, net.prefix(topo.host_of("world").name))
        profiles = {}
        for h in topo.hosts:
            if h.link_profile is not None:
                link = load_faults(h.link_profile).host
                net.shape(h.name, link)
                profiles[h.name] = {"profile": h.link_profile, "rate_kbit": link.rate_kbit, "packet_loss": link.loss}
                opts.role_faults.update({role: str(fault_file(h.link_profile)) for role in h.roles})

        def partitions(group, run_id):
            started = group.logdir / "summary.started"

            def cut(p: Partition):
                while not started.exists() and group.procs["world"].poll() is None:
                    time.sleep(0.05)
                time.sleep(p.at_s)
                if group.procs["world"].poll() is not None:  # the run is over: no cut after it
                    return
                net.link(p.host, False)
                events.append(f"t={p.at_s:.1f}s: link of {p.host} down")
                time.sleep(p.duration_s)
                net.link(p.host, True)
                events.append(f"t={p.at_s + p.duration_s:.1f}s: link of {p.host} up")
            for p in topo.partitions:
                threading.Thread(target=cut, args=(p,), daemon=True).start()

        summary = run(opts, on_started=partitions)
        summary["partitions"] = events
        summary["link_profiles"] = profiles  # beside the message loss the receivers saw (faults_detected)
        summary["hosts"] = {h.name: {"address": h.address, "roles": list(h.roles), "netns": net.ns[h.name]}
                            for h in topo.hosts}
        return summary
    finally:
        net.teardown()
        for s, h in old.items():
            signal.signal(s, h)


def main(args) -> int:
    import json

    try:
        s = deploy(args.topology)
    except PermissionError as exc:
        print(f"bench deploy: {exc}", file=sys.stderr)
        return 2
    except LaunchError as exc:
        print(f"bench deploy: {exc}", file=sys.stderr)
        return 1
    except RunInterrupted as stop:
        print(format_summary(stop.summary))
        return 128 + stop.signum
    if args.json:
        print(json.dumps({k: v for k, v in s.items() if k != "latency_ms"}, default=float))
    else:
        print(format_summary(s))
        for e in s["partitions"]:
            print(f"partition: {e}")
    return 0
