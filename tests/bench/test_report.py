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


def test_every_entry_is_a_command_bench_accepts():
    """A typo in an entry would surface only after hours of regeneration: each parses, and writes where it says."""
    import shlex

    from bench.cli.main import build_parser

    from bench.experiments.report import commands

    parser = build_parser()
    for e in ENTRIES:
        if e.kind == "training":
            continue  # a recipe (ALGO, S, K), listed, never run by bench report
        outs = []
        for argv in commands(e, "/scratch"):
            args = parser.parse_args(argv[1:])
            assert args.func, e.name
            out = (getattr(args, "out", None) or getattr(args, "summary", None) or getattr(args, "png", None)
                   or getattr(args, "record", None) or e.stdout)
            assert out, (e.name, argv)
            outs.append(out)
        assert all(any(o.startswith(x.rstrip("/") + "/") or o == x for x in outs) for o in e.outputs), (e.name, outs)
        assert all(o.startswith("results/") for o in e.outputs), e.name


def test_the_executor_goes_to_the_tables_that_take_it_never_to_real_time():
    from bench.experiments.report import executor_flags

    by = {e.name: e for e in ENTRIES}
    assert executor_flags(by["eval"], "ray", "127.0.0.1:6379") == ["--executor", "ray", "--address", "127.0.0.1:6379"]
    assert executor_flags(by["falsify_ta-tricod"], "process") == ["--executor", "process"]
    assert executor_flags(by["sensitivity"], "ray") == [] and executor_flags(by["faults_realtime"], "ray") == []
    assert executor_flags(by["eval"], None) == []
    from bench.cli.main import build_parser  # the static list agrees with the commands' own parsers
    from bench.experiments.report import commands

    parser = build_parser()
    for e in ENTRIES:
        if e.kind == "table":
            takes = "executor" in vars(parser.parse_args(commands(e)[0][1:]))
            assert bool(executor_flags(e, "ray")) == takes, e.name


def test_a_stamp_names_a_clean_commit_when_only_results_changed(tmp_path, monkeypatch):
    """A regenerated table rewrites its own outputs before it is stamped: those do not make the commit '+changes';
    an edited source does."""
    import bench.experiments.report as report

    def git(*args):
        subprocess.run(["git", "-c", "user.name=t", "-c", "user.email=t@t", *args], cwd=tmp_path, check=True,
                       capture_output=True)

    (tmp_path / "results").mkdir()
    (tmp_path / "results" / "t.md").write_text("old\n")
    (tmp_path / "code.py").write_text("x = 1\n")
    git("init", "-q")
    git("add", ".")
    git("commit", "-qm", "c")
    monkeypatch.setattr(report, "ROOT", tmp_path)
    head = report._commit()
    assert head and "+" not in head
    (tmp_path / "results" / "t.md").write_text("new\n")
    assert report._commit() == head
    (tmp_path / "code.py").write_text("x = 2\n")
    assert report._commit() == head + "+changes"


def test_a_printed_table_goes_to_its_file_and_is_stamped(tmp_path):
    out = tmp_path / "formation" / "formation.txt"
    e = Entry("formation", "table", "bench formation --seeds 1", (str(out),), stdout=str(out))
    stamp = regenerate(e, tmp_path / "stamps.json")
    text = out.read_text()
    assert "hil_leader_breakdown/breakdown_early" in text and "seed 0: breakdown at" in text and "seed 1" not in text
    assert "bench.experiments.formation_report" in stamp["modules"]
    assert any(f.startswith("configs/scenarios/hil_static_obstruction") for f in stamp["files"])


def test_a_figure_is_drawn_from_a_recording_made_in_a_scratch_directory(tmp_path):
    """Two commands, the first's recording in ``{tmp}`` (gone after), the second's PNG kept and stamped with the
    modules of both (the run's nodes included)."""
    from bench.experiments.report import commands

    png = tmp_path / "fig.png"
    e = Entry("fig", "table", f"bench run --scenario traffic_accident --seed 3 --max-steps 20 --record {{tmp}}/r.rrd "
              f"&& bench analyze {{tmp}}/r.rrd --png {png}", (str(png),))
    assert commands(e, "/s")[0][-1] == "/s/r.rrd" and commands(e, "/s")[1][1:3] == ["analyze", "/s/r.rrd"]
    stamp = regenerate(e, tmp_path / "stamps.json")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "bench.runtime.protocol" in stamp["modules"] and "dashboards.analyze" in stamp["modules"]
    # the nodes run as ``python -m bench.runtime.X``: each its own module, not ``__main__``
    assert {"bench.runtime.world_server", "bench.runtime.coordinator_node"} <= set(stamp["modules"])
    assert not list(tmp_path.rglob("*.rrd"))


def test_a_broken_bound_is_a_result_only_when_the_tables_were_written(tmp_path):
    """A campaign that exits 1 because a fault caused a collision has written its table: stamped. The same exit
    without a fresh table (a crash) is a failure."""
    import time

    from bench.experiments.report import _reported

    out = tmp_path / "results" / "c.md"
    e = Entry("c", "timing", "bench faults campaign --out results", ("results/c.md",), broken_exit=1)
    t0 = time.time()
    out.parent.mkdir(parents=True)
    out.write_text("table\n")
    assert _reported(e, 1, tmp_path, t0)
    assert not _reported(e, 2, tmp_path, t0)  # another code: a failure
    assert not _reported(Entry("d", "timing", "bench x", ("results/c.md",)), 1, tmp_path, t0)  # none declared
    assert not _reported(e, 1, tmp_path, t0 + 60.0)  # the table is older than the run: it crashed before writing


def test_a_stale_study_starts_over_and_an_unstamped_one_resumes(tmp_path):
    """A falsification study resumes from its database: regenerated because its code changed, that database (made by
    the old code) goes first, else the new stamp would vouch for the old evaluations; an unfinished one resumes."""
    from bench.experiments.report import todo

    study = next(e for e in ENTRIES if e.name == "falsify_ta-tricod")
    assert set(study.restart) == {"results/falsification/ta-tricod/study.db",
                                  "results/falsification/ta-tricod/counterexamples"}
    assert set(study.restart) <= set(study.outputs)
    rows = [{"state": s} for s in ("stale", "unstamped", "fresh")]
    assert todo((study, study, study), rows) == [(study, True), (study, False)]
    out = tmp_path / "formation.txt"
    db, kept = tmp_path / "s" / "study.db", tmp_path / "s" / "counterexamples" / "t1.yaml"
    e = Entry("formation", "table", "bench formation --seeds 1", (str(out), str(db)), stdout=str(out),
              restart=(str(db), str(kept.parent)))
    for f in (db, kept):
        f.parent.mkdir(parents=True, exist_ok=True)
        f.write_text("old")
    regenerate(e, tmp_path / "stamps.json", restart=False)
    assert db.read_text() == "old" and kept.is_file()
    regenerate(e, tmp_path / "stamps.json", restart=True)
    assert not db.exists() and not kept.parent.exists() and out.is_file()


def test_a_summary_is_stale_while_a_study_it_gathers_is(tmp_path):
    """The falsification summary reads the studies' falsify.json: stamped with their hashes, and stale while any study
    it gathers is not fresh (the table would change when that study is regenerated)."""
    from bench.experiments.report import gathered, sha256

    summary = next(e for e in ENTRIES if e.name == "falsification")
    assert "falsify_hi-tricod" in summary.gathers and "falsify_ta-ppo-random" in summary.gathers
    files = gathered(summary)
    assert files["results/falsification/hi-tricod/falsify.json"] == sha256(
        ROOT / "results/falsification/hi-tricod/falsify.json")
    (tmp_path / "study.json").write_text("{}")
    study = Entry("study", "table", "bench falsify --out x", ("study.json",))
    total = Entry("total", "table", "bench falsify --summary x", ("total.md",), gathers=("study",))
    stamps = {"study": {"files": {"study.json": sha256(tmp_path / "study.json")}, "modules": {}},
              "total": {"files": {}, "modules": {}}}
    assert [r["state"] for r in check(stamps, (study, total), root=tmp_path)] == ["fresh", "fresh"]
    (tmp_path / "study.json").write_text('{"evaluations": 1}')
    rows = check(stamps, (study, total), root=tmp_path)
    assert [r["state"] for r in rows] == ["stale", "stale"] and rows[1]["changed"] == ["entry study (stale)"]
    del stamps["study"]
    assert check(stamps, (study, total), root=tmp_path)[1]["changed"] == ["entry study (unstamped)"]
