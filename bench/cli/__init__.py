"""The command line: bench <command> (``bench.cli.main``)."""

from bench.cli.main import main  # noqa: F401 - the console script
