"""The TriCoD testbench, by concern (each sub-package imports only those listed before it):

* ``bench.runtime``: the wire messages (``protocol``), the Zenoh bus, fault injection, the router, the
  three node kinds (``world_server``, ``agent_node``, ``coordinator_node``) and the decision pipeline they
  share with the in-process runner (``decision``, ``inprocess``);
* ``bench.orchestration``: starting runs (``launcher`` = ``bench run``, ``deploy``, ``compose``,
  ``process_plan``), their summaries, task executors, config validation;
* ``bench.experiments``: evaluation tables, cross-density transfer, the DRL comparison, the formation
  cases, the fault campaign;
* ``bench.perf``: the benchmarks of ``bench perf``;
* ``bench.cli``: the command line.

docs/architecture.md draws the tick flow.
"""
