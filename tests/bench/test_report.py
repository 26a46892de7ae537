"""bench report: a table's stamp records what made it (every process's modules and the configs it read); a change of
one config makes exactly the tables that read it stale."""

import json
import shutil
import subprocess
import sys

from bench.experiments.report import ENTRIES, ROOT, Entry, check, regenerate


def test_a_changed_config_makes_only_the_tables_that_read_it_stale(tmp_path):
    stamps = tmp_path / "stamps.json"
    ta = Entry("ta", "table", f"bench eval --scenarios traffic_accident --policies rule --seeds 3 --out {tmp_path}/ta",
               ())
    hi = Entry("hi", "table", f"bench eval --scenarios human_interference --policies rule --seeds 3 --out "
               f"{tmp_path}/hi", ())
    for e in (ta, hi):
        regenerate(e, stamps)
    s = json.loads(stamps.read_text())
    assert "configs/scenarios/traffic_accident.yaml" in s["ta"]["files"] and "configs/shield.yaml" in s["ta"]["files"]
    assert "configs/scenarios/traffic_accident.yaml" not in s["hi"]["files"]
    assert "world.env" in s["ta"]["modules"]  # imported by the pool's worker, not the command's own process
    assert s["ta"]["command"] == ta.command and s["ta"]["commit"]
    assert [r["state"] for r in check(s, (ta, hi))] == ["fresh", "fresh"]
    # the same tree elsewhere, with one scenario file changed
    root = tmp_path / "tree"
    for stamp in s.values():
        for f in list(stamp["files"]) + [m["file"] for m in stamp["modules"].values()]:
            (root / f).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy(ROOT / f, root / f)
    changed = root / "configs/scenarios/traffic_accident.yaml"
    changed.write_text(changed.read_text() + "\n# a change\n")
    rows = {r["name"]: r for r in check(s, (ta, hi), root=root)}
    assert rows["ta"]["state"] == "stale" and rows["ta"]["changed"] == ["file configs/scenarios/traffic_accident.yaml"]
    assert rows["hi"]["state"] == "fresh"
    (root / s["hi"]["modules"]["world.env"]["file"]).write_text("# changed\n")  # code both imported
    assert {r["state"] for r in check(s, (ta, hi), root=root)} == {"stale"}


def test_check_lists_every_entry_and_runs_nothing(tmp_path):
    r = subprocess.run([sys.executable, "-m", "bench.cli", "report", "--check", "--json"], capture_output=True,
                       text=True, timeout=120, cwd=tmp_path)
    out = json.loads(r.stdout)
    assert [e["name"] for e in out["entries"]] == [e.name for e in ENTRIES]
    assert r.returncode == (1 if out["stale"] or out["orphans"] else 0)
    assert all(e["state"] in ("fresh", "stale", "unstamped", "stamped", "listed") for e in out["entries"])


def test_a_result_no_command_writes_is_named(tmp_path):
    from bench.experiments.report import orphans

    e = Entry("t", "table", "bench eval --out results/t", ("results/t/eval.md", "results/curves"))
    for f in ("results/t/eval.md", "results/curves/a/b.csv", "results/t/old_name.md", "results/stamps.json"):
        (tmp_path / f).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / f).write_text("x")
    assert orphans((e,), root=tmp_path) == ["results/t/old_name.md"]
