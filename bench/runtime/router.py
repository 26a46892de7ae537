"""The Zenoh router: a Python session in router mode (no zenohd binary is needed)."""

from __future__ import annotations

import argparse
import sys

from bench.runtime.bus import DEFAULT_ENDPOINT, open_session, zenoh_config
from bench.runtime.node_common import (
    StopFlag,
    add_rt_priority,
    realtime_scheduling,
    zenoh_file,
)
from world.typed_config import ConfigError


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="bench-router")
    p.add_argument("--listen", default=DEFAULT_ENDPOINT, help="endpoint(s), comma separated")
    p.add_argument("--zenoh-config", default=None, help="Zenoh config file (json5) the session starts from")
    add_rt_priority(p)
    args = p.parse_args(argv)
    realtime_scheduling(args.rt_priority, "router")
    stop = StopFlag()
    listen = [e.strip() for e in args.listen.split(",") if e.strip()]
    try:
        session = open_session(zenoh_config("router", listen=listen, file=zenoh_file(args.zenoh_config, "router")))
    except ConfigError as exc:
        print(f"router: {exc}", file=sys.stderr, flush=True)
        return 2
    except Exception as exc:  # noqa: BLE001 - report and exit cleanly
        print(f"router: cannot listen on {listen}: {exc}", file=sys.stderr, flush=True)
        return 2
    print(f"router: listening on {', '.join(listen)}; watch with any Zenoh client on tricod/<run_id>/**",
          file=sys.stderr, flush=True)
    try:
        while not stop.wait(0.5):
            pass
    finally:
        session.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
