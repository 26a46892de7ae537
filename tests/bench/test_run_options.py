"""bench run's command line is generated from RunOptions: one definition, defaults that agree."""

import pytest

from bench.cli.main import build_parser
from bench.runtime.run_options import RunOptions, from_args, options


def _parse(*argv):
    return from_args(build_parser().parse_args(["run", *argv]))


def test_defaults_of_bench_run_are_those_of_run_options():
    assert _parse() == RunOptions()
    assert RunOptions().scenario == "traffic_accident"  # as bench train and the world node


def test_every_option_reaches_run_options():
    o = _parse("--scenario", "flow_oscillation", "--no-fsm", "--external-agents", "1,2", "--viewer-memory-limit",
               "2GB", "--deadline", "0.5", "--max-steps", "30", "--mode", "realtime", "--viewer")
    assert (o.scenario, o.fsm, o.external_agents, o.viewer_memory, o.deadline, o.max_steps, o.mode, o.viewer) == \
        ("flow_oscillation", False, [1, 2], "2GB", 0.5, 30, "realtime", True)
    flags = {a.dest for a in build_parser()._subparsers._group_actions[0].choices["run"]._actions}
    assert {o.name for o in options() if o.cli} <= flags


def test_bad_values_are_refused_naming_the_option(capsys):
    with pytest.raises(SystemExit):
        _parse("--external-agents", "one")
    assert "--external-agents" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        _parse("--mode", "fast")
    assert "--mode" in capsys.readouterr().err


def test_bench_agent_takes_every_option_of_the_agent_node():
    from bench.runtime import agent_node

    argv = ["--vehicle", "2", "--run-id", "r1", "--connect", "tcp/10.0.0.1:7447", "--policy", "rule", "--seed", "4",
            "--record", "a.rrd", "--recording-id", "r1", "--viewer-url", "rerun+http://h:9876/proxy",
            "--stats", "s.json", "--faults", "f.yaml", "--zenoh-config", "z.json5", "--log-level", "INFO"]
    via_bench = vars(build_parser().parse_args(["agent", *argv]))
    node = vars(agent_node.parse(argv))
    assert {k: v for k, v in via_bench.items() if k not in ("cmd", "func")} == node


def test_the_world_node_gets_the_run_options_it_takes():
    from bench.runtime import world_server
    from bench.runtime.run_options import WORLD_OPTIONS, node_args

    opts = RunOptions(scenario="flow_oscillation", variant="stop_and_go", density="hard", n_cavs=4, episodes=3,
                      seed=7, max_steps=90, mode="realtime", deadline=2.5, join_timeout=9.0, retransmit=0.05,
                      frame_every=5, policy="rule")
    args = world_server.parse(["--run-id", "r", *node_args(opts, WORLD_OPTIONS)])
    assert {k: getattr(args, k) for k in WORLD_OPTIONS} == {k: getattr(opts, k) for k in WORLD_OPTIONS}
    defaults = world_server.parse(["--run-id", "r", *node_args(RunOptions(), WORLD_OPTIONS)])
    assert {k: getattr(defaults, k) for k in WORLD_OPTIONS} == {k: getattr(RunOptions(), k) for k in WORLD_OPTIONS}


def test_the_coordinator_gets_the_run_options_it_takes():
    from bench.runtime import coordinator_node
    from bench.runtime.run_options import COORDINATOR_OPTIONS, node_args

    for opts in (RunOptions(), RunOptions(projection="exhaustive", fsm=False, horizon=30, shield="s.yaml", seed=3)):
        args = coordinator_node.parse(["--run-id", "r", "--n-cavs", "3", *node_args(opts, COORDINATOR_OPTIONS)])
        assert {k: getattr(args, k) for k in COORDINATOR_OPTIONS} == {k: getattr(opts, k) for k in COORDINATOR_OPTIONS}
