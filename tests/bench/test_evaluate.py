from bench.evaluate import evaluate, run_episodes, to_markdown


def test_fixed_policy_fixed_seeds_reproducible_to_the_last_digit():
    a = run_episodes("suplc", "traffic_accident", [3, 4])
    b = run_episodes("suplc", "traffic_accident", [3, 4])
    assert a == b
    assert run_episodes("siplc", "traffic_accident", [3]) == run_episodes("siplc", "traffic_accident", [3])


def test_eval_table_in_parallel_equals_serial():
    t = evaluate(("suplc", "rule"), ("traffic_accident",), episodes=2, seed=10, workers=2, progress=False)
    serial = run_episodes("rule", "traffic_accident", [10, 11])
    assert t["traffic_accident"]["rule"]["per_episode"] == serial
    md = to_markdown(t, "bench eval ...")
    assert "| traffic_accident | suplc |" in md and "[" in md  # the paper's value beside ours
