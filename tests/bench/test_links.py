"""Direct links: the bench's processes join through the router and then talk to each other, one hop a message."""

import subprocess
import sys
import threading
import time

from bench.orchestration.launcher import RunOptions
from bench.orchestration.process_plan import process_commands
from bench.runtime import protocol as P
from bench.runtime.bus import Bus, peer_listen


def _router(endpoint):
    router = subprocess.Popen([sys.executable, "-m", "bench.runtime.router", "--listen", endpoint],
                              stderr=subprocess.PIPE, text=True)
    assert "listening on" in router.stderr.readline()
    return router


def _until(cond, timeout=5.0):
    t0 = time.time()
    while not cond() and time.time() - t0 < timeout:
        time.sleep(0.05)
    return cond()


def _event(i):
    return P.Event(episode=0, step=i, event="ping", source="test", cav=-1, detail={})


def test_direct_links_carry_messages_without_the_router(endpoint):
    router = _router(endpoint)
    a = b = None
    try:
        a, b = Bus(endpoint, "r1", "world", "0", links="direct"), Bus(endpoint, "r1", "coordinator", "0", links="direct")
        assert _until(lambda: b.session.info.zid() in list(a.session.info.peers_zid()))  # a link of their own
        got, seen = [], threading.Event()
        b.subscribe(b.key("events"), P.Event, lambda m, k: (got.append(m.step), seen.set()))
        b.prepare(b.key("events"))
        time.sleep(0.3)
        router.terminate()
        router.wait(10)
        for i in range(3):  # the router is gone: the direct link still carries them
            a.publish(a.key("events"), _event(i))
        assert _until(lambda: len(got) == 3) and got == [0, 1, 2]
    finally:
        for bus in (a, b):
            if bus is not None:
                bus.session.close()
        router.kill()


def test_routed_links_and_config_files_go_through_the_router(endpoint, tmp_path):
    router = _router(endpoint)
    buses = []
    try:
        f = tmp_path / "z.json5"
        f.write_text("{}")
        buses = [Bus(endpoint, "r1", "world", "0", links="routed"), Bus(endpoint, "r1", "coordinator", "0"),
                 Bus(endpoint, "r1", "agent", "0", links="direct", zenoh_file=str(f))]
        assert [b.links for b in buses] == ["routed", "routed", "routed"]  # a profile's access control needs it
        time.sleep(0.5)
        assert all(not list(b.session.info.peers_zid()) and list(b.session.info.routers_zid()) for b in buses)
    finally:
        for bus in buses:
            bus.session.close()
        router.terminate()
        router.wait(10)


def test_every_process_of_a_run_gets_its_links(tmp_path):
    for links in ("direct", "routed"):
        cmds = process_commands(RunOptions(scenario="hil_leader_breakdown", policy="rule", links=links), "r1", 3,
                                tmp_path)
        for name, cmd in cmds.items():
            if name != "router":
                assert cmd[cmd.index("--links") + 1] == links, name
    assert peer_listen("tcp/127.0.0.1:7447") == "tcp/127.0.0.1:0"  # a local router: loopback only
    assert peer_listen("tcp/10.77.0.1:7447") == "tcp/0.0.0.0:0"  # another host's: reachable from the others
