"""The options of a run, defined once: ``RunOptions`` (what ``launcher.run`` takes) and, from its fields,
the ``bench run`` command line (``add_arguments``, ``from_args``).

``RunOptions`` is a msgspec record, as every configuration is (``world.typed_config``): each field's annotation
carries its help text and, where the flag is not ``--<name>``, the flag (``--no-fsm`` negates ``fsm``); ``CODE``
marks what only code sets (deployment prefixes); ``Literal`` types are the flag's choices.
"""

from __future__ import annotations

import argparse
import types
import typing
from typing import Annotated, Literal

import msgspec

from bench.runtime.node_common import DEFAULT_ENDPOINT, DEFAULT_PLUGIN_TIMEOUT, LINKS, PLUGIN_TIMEOUT_HELP
from world.typed_config import ConfigError, explain


def doc(help: str | None, flag: str | None = None, cli: bool = True) -> msgspec.Meta:
    """A run option's help text and flag (``cli=False``: set by code only)."""
    return msgspec.Meta(description=help, extra={"flag": flag, "cli": cli})


CODE = doc(None, cli=False)


class RunOptions(msgspec.Struct, kw_only=True):
    scenario: Annotated[str, doc("scenario name or YAML file (configs/scenarios/)")] = "traffic_accident"
    variant: Annotated[str | None, doc("the scenario's variant (default: one at random per episode)")] = None
    density: Annotated[str | None, doc("simple | medium | hard | veh/km/lane")] = None
    n_cavs: Annotated[int | None, doc("platoon size (default: the scenario's)")] = None
    episodes: Annotated[int, doc("consecutive episodes (seeds seed, seed + 1, ...)")] = 1
    seed: Annotated[int, doc("the first episode's seed")] = 0
    mode: Annotated[Literal["lockstep", "realtime"], doc(
        "lockstep: the world waits for each command; realtime: it ticks at the scenario rate")] = "lockstep"
    record: Annotated[str | None, doc("write the run's Rerun recording (.rrd)")] = None
    viewer: Annotated[bool, doc("open (or serve) a Rerun viewer")] = False
    viewer_memory: Annotated[str, doc("the viewer's memory limit (e.g. 4GB or 25%%); beyond it the oldest data is "
                                      "dropped", flag="--viewer-memory-limit")] = "25%"
    workdir: Annotated[str | None, doc("keep the run's logs, stats and Rerun parts here (default: a temporary "
                                       "directory, removed)")] = None
    policy: Annotated[str, doc("agents' policy: tricod | rule | cruise | random | lqr | PKG.MODULE:NAME (a "
                               "plug-in: agents.interface) | the name of an installed one")] = "tricod"
    checkpoint: Annotated[str | None, doc("the agents' policy file (default: the shipped one of the scenario)")] = None
    projection: Annotated[str, doc("the coordinator's projection: identity | priority | exhaustive | PKG.MODULE:NAME "
                                   "(a plug-in, unshielded: agents.interface) | the name of an installed one")] = \
        "priority"
    fsm: Annotated[bool, doc("always S2 (DRL + projection), never LQR", flag="--no-fsm")] = True
    horizon: Annotated[int, doc("twin-world horizon T_n [steps]")] = 15
    shield: Annotated[str | None, doc("shield YAML (default configs/shield.yaml)")] = None
    external_agents: Annotated[list[int], doc("vehicles whose agents are started by hand, e.g. 1,2")] = []
    endpoint: Annotated[str, doc("router endpoint")] = DEFAULT_ENDPOINT
    router: Annotated[Literal["internal", "external"], doc(
        "internal: start a router at --endpoint; external: join the one already there")] = "internal"
    zenoh_config: Annotated[str | None, doc(
        "Zenoh config file (json5) every process's session starts from, or a directory of per-process profiles "
        "<process>.json5 (bench certs: mutual TLS, access control)")] = None
    links: Annotated[Literal[LINKS], doc(
        "direct: the processes connect to each other (Zenoh peers, found through the router; one hop a message); "
        "routed: every message through the router (clients; always so with --zenoh-config, whose access control "
        "the router enforces)")] = "direct"
    run_id: Annotated[str | None, doc("the run's id (default: a new one)")] = None
    faults: Annotated[str | None, doc("fault-injection YAML")] = None
    max_steps: Annotated[int | None, doc("cut episodes after this many steps")] = None
    deadline: Annotated[float, doc("lockstep command deadline [s]; without a live coordinator the world falls back "
                                   "at once")] = 10.0
    retransmit: Annotated[float, doc("lockstep: re-send a tick whose command has not come after this [s] (receivers "
                                     "de-duplicate)")] = 0.25
    join_timeout: Annotated[float, doc(
        "wait this long for the agents and the coordinator [s] (a fresh install's first run compiles the "
        "twin-world kernels first, ~50 s on 2 cores, unless `bench warmup` ran)")] = 180.0
    rt_priority: Annotated[int, doc(
        "run the router, the world, the agents and the coordinator under the SCHED_RR real-time scheduler at this "
        "priority (1-99; 0: the default scheduler): other load on the host then waits for a tick (needs root or "
        "CAP_SYS_NICE)")] = 0
    frame_every: Annotated[int, doc("log a rendered frame every N steps")] = 0
    plugin_timeout: Annotated[float, doc(PLUGIN_TIMEOUT_HELP)] = DEFAULT_PLUGIN_TIMEOUT
    log_level: Annotated[str, CODE] = "WARNING"
    exec_prefix: Annotated[dict, CODE] = {}  # role -> command prefix (e.g. ip netns exec NS)
    role_faults: Annotated[dict, CODE] = {}  # role (agent1, ...) -> its own fault plan (a host's link)
    probe_prefix: Annotated[list, CODE] = []  # where to probe the router's port from


def _int_list(text: str) -> list[int]:
    try:
        return [int(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated vehicle numbers, got {text!r}") from None


# the options the world node takes from a run (bench.runtime.world_server), as bench run names them
WORLD_OPTIONS = ("scenario", "variant", "density", "n_cavs", "episodes", "seed", "max_steps", "mode", "deadline",
                 "join_timeout", "retransmit", "frame_every", "policy", "shield", "horizon")


# ... and the coordinator (bench.runtime.coordinator_node; its own --deadline is the proposals' deadline)
COORDINATOR_OPTIONS = ("projection", "fsm", "horizon", "shield", "seed", "mode")


class Option(typing.NamedTuple):
    name: str
    type: object  # the annotation, without its Annotated metadata and its None
    default: object
    help: str | None
    flag: str
    cli: bool


def options() -> list[Option]:
    """``RunOptions``' fields, as the command line sees them."""
    hints = typing.get_type_hints(RunOptions, include_extras=True)
    out = []
    for f in msgspec.structs.fields(RunOptions):
        tp, meta = hints[f.name], msgspec.Meta()
        if typing.get_origin(tp) is Annotated:
            tp, meta = typing.get_args(tp)[0], typing.get_args(tp)[1]
        extra = meta.extra or {}
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        if typing.get_origin(tp) in (typing.Union, types.UnionType) and len(args) == 1:
            tp = args[0]
        default = f.default if f.default is not msgspec.NODEFAULT else f.default_factory()
        out.append(Option(f.name, tp, default, meta.description, extra.get("flag") or
                          "--" + f.name.replace("_", "-"), extra.get("cli", True)))
    return out


def add_arguments(parser: argparse.ArgumentParser, names: tuple[str, ...] | None = None) -> None:
    """One ``--flag`` per ``RunOptions`` field that the command line sets (only ``names``, if given)."""
    for o in options():
        if not o.cli or (names is not None and o.name not in names):
            continue
        kw = {"dest": o.name, "help": o.help}
        if o.default is True:
            parser.add_argument(o.flag, action="store_false", **kw)
        elif o.default is False:
            parser.add_argument(o.flag, action="store_true", **kw)
        elif typing.get_origin(o.type) is list:
            parser.add_argument(o.flag, type=_int_list, default=[], **kw)
        elif typing.get_origin(o.type) is Literal:
            parser.add_argument(o.flag, default=o.default, choices=typing.get_args(o.type), **kw)
        else:
            parser.add_argument(o.flag, type=o.type, default=o.default, **kw)


def node_args(opts: RunOptions, names: tuple[str, ...]) -> list[str]:
    """The command-line arguments that pass ``names`` of ``opts`` to a node parsing them with ``add_arguments``."""
    out = []
    for o in options():
        if o.name in names:
            v = getattr(opts, o.name)
            if isinstance(v, bool):
                out += [o.flag] if v != o.default else []
            elif v is not None:
                out += [o.flag, str(v)]
    return out


def from_args(args: argparse.Namespace) -> RunOptions:
    """The options of a parsed command line, checked as any configuration is (msgspec)."""
    data = {o.name: getattr(args, o.name) for o in options() if o.cli}
    try:
        return msgspec.convert(data, RunOptions)
    except msgspec.ValidationError as exc:
        raise ConfigError(explain(str(exc), RunOptions, data, "bench run")) from None
