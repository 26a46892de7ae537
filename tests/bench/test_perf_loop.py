"""``bench perf loop``: a real distributed run (router, world, agents, coordinator), timed per tick and per stage."""

from bench.perf.suite import format_loop, perf_loop

STAGES = {"state_transit", "agents", "proposal_transit", "coordinator", "decide", "command_transit"}


def test_perf_loop_times_every_tick_and_says_where_the_time_goes(endpoint):
    r = perf_loop(ticks=30, endpoint=endpoint, projection="priority", n_cavs=3, seed=7)
    assert (r["ticks"], r["projection"], r["n_cavs"], r["seed"]) == (30, "priority", 3, 7)  # 3 episodes x 10 steps
    assert set(r["stages"]) == STAGES
    assert all(0 <= v["p50"] <= v["p99"] for v in r["stages"].values())
    assert r["stages"]["decide"]["p50"] > 0  # the coordinator timed its decisions
    assert 0 < r["p50_ms"] <= r["p99_ms"] <= r["max_ms"] and 0 < r["raw_rtt_p50_ms"] <= r["raw_rtt_p99_ms"]
    assert set(r["cpu_ms_per_tick"]) == {"world", "coordinator", "agent"}
    text = format_loop(r)
    assert "30 ticks from seed 7" in text and "decide" in text
