"""Where the independent tasks of a sweep run: a local process pool, or a Ray cluster.

``run_tasks(fn, tasks, workers, executor, address)`` yields ``fn(task)`` results as they
finish (in any order; callers put them in order by key).  Every task is seeded and
self-contained, so a sweep gives the same results on either executor
(``tests/bench/test_executors.py``).

* ``process``: ``ProcessPoolExecutor`` with ``workers`` spawned interpreters;
* ``ray`` (``pip install -e '.[ray]'``): each task a Ray task of one CPU, on the cluster at
  ``address`` (``HOST:PORT`` of its head, ``ray://HOST:10001`` or ``auto``), else a local Ray of ``workers`` CPUs.  The
  cluster's nodes need the bench installed (the image of the ``Dockerfile``), and a plug-in importable: the
  driver's ``PYTHONPATH`` goes to every worker (``runtime_env``), so a path that exists on the nodes works.
"""

from __future__ import annotations

import os
from concurrent.futures import ProcessPoolExecutor, as_completed
from multiprocessing import get_context
from typing import Callable, Iterator

EXECUTORS = ("process", "ray")


def run_tasks(fn: Callable, tasks: list, workers: int | None = None, executor: str = "process",
              address: str | None = None) -> Iterator:
    workers = workers or os.cpu_count() or 2
    if executor == "process":
        with ProcessPoolExecutor(workers, mp_context=get_context("spawn")) as ex:
            for f in as_completed([ex.submit(fn, t) for t in tasks]):
                yield f.result()
        return
    if executor != "ray":
        raise ValueError(f"--executor {executor!r}: choose one of {EXECUTORS}")
    yield from _ray_tasks(fn, tasks, workers, address)


def _driver_ip(address: str) -> dict:
    """A driver joining a cluster by its GCS address (``HOST:PORT``) names itself by the interface it reaches that
    host on: on another address than its nodes (a cluster bound to 127.0.0.1) it would wait forever."""
    import socket

    if address == "auto" or address.startswith("ray://") or ":" not in address:
        return {}
    host, port = address.rsplit(":", 1)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        try:
            s.connect((host, int(port)))  # UDP: no packet sent, only the route chosen
        except (OSError, ValueError):
            return {}
        return {"_node_ip_address": s.getsockname()[0]}


def _ray_tasks(fn, tasks, workers, address):
    try:
        import ray  # optional: the [ray] extra
    except ImportError:
        raise SystemExit("--executor ray: Ray is not installed; pip install -e '.[ray]'") from None
    started = not ray.is_initialized()
    if started:
        # no address: a Ray of our own ("local"), never a cluster left running on this machine or named by RAY_ADDRESS
        kw = {"address": address, **_driver_ip(address)} if address else {"address": "local", "num_cpus": workers}
        if os.environ.get("PYTHONPATH"):  # plug-ins (agents.interface) on the path: the workers import them too
            kw["runtime_env"] = {"env_vars": {"PYTHONPATH": os.environ["PYTHONPATH"]}}
        ray.init(include_dashboard=False, log_to_driver=False, **kw)
    try:
        remote = ray.remote(num_cpus=1)(fn)
        pending = [remote.remote(t) for t in tasks]
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            yield ray.get(done[0])
    finally:
        if started:
            ray.shutdown()
