"""The TriCoD testbench: protocol, bus, coordinator, processes, launcher, evaluation, perf, CLI."""
