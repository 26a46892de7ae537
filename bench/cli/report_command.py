"""``bench report``: its parser and command (``bench.experiments.report``)."""

from __future__ import annotations


def add_report(sub) -> None:
    r = sub.add_parser("report", help="regenerate every committed table that is stale or unstamped, stamping it "
                       "with commit, command and fingerprint; --check lists them, running nothing")
    r.add_argument("--check", action="store_true", help="compare the fingerprints with the tree; exit 1 if any "
                   "table is stale or unstamped")
    r.add_argument("--only", default=None, help="these entries (comma-separated); a timing entry named here is "
                   "re-run too")
    r.add_argument("--json", action="store_true")
    r.add_argument("--executor", choices=["process", "ray"], default=None, help="run the tables' tasks here "
                   "(each command that takes --executor; timing entries always run alone)")
    r.add_argument("--address", default=None, help="--executor ray: the cluster (HOST:PORT of its head)")
    r.set_defaults(func=_report)


def _report(args) -> int:
    from bench.experiments import report  # lazy: as every command, its module only when run

    return report.main(args)
