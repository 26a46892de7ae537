"""An agent for one CAV that speaks the bench's wire protocol with nothing of the project: zenoh and json only.

What a controller on other hardware (or in another language) does: announce itself with a liveliness token, read its
CAV's LocalObs, answer every tick with a Proposal, both JSON objects as docs/protocol.md and `bench schema` define.

    bench run --external-agents 2 --run-id R1 --endpoint tcp/127.0.0.1:7447 &
    python examples/external_agent.py --connect tcp/127.0.0.1:7447 --run-id R1 --vehicle 2

It proposes by a rule: decelerate when the vehicle ahead in its lane is close, else cruise; its formation-mode
acceleration is a proportional gap keeper.  It ends with the world's stream (or after --idle-s without a tick) and
prints one JSON line: proposals sent, and which of the project's modules it imported (none).
"""

import argparse
import json
import sys
import threading
import time

import zenoh

X_RANGE, Y_RANGE, V_RANGE = 200.0, 12.0, 80.0  # the observation's normalisation [m], [m], [m/s] (docs/protocol.md)
CRUISE = [0.02, 0.02, 0.03, 0.13, 0.80]  # LEFT, RIGHT, ACCELERATE, DECELERATE, CRUISE
SLOW_DOWN = [0.02, 0.02, 0.01, 0.85, 0.10]


def decide(obs: list[list[float]]) -> tuple[list[float], float]:
    """Probabilities and an acceleration from a K x 6 observation (rows: presence, x, y, vx, vy, platoon)."""
    gap, closing = None, 0.0
    for presence, x, y, vx, _vy, _platoon in obs[1:]:
        dx, dy = x * X_RANGE, y * Y_RANGE
        if presence and dx > 0 and abs(dy) < 2.0 and (gap is None or dx < gap):
            gap, closing = dx - 5.0, -vx * V_RANGE  # bumper to bumper; closing > 0: it is slower
    speed = obs[0][3] * V_RANGE
    if gap is None:
        return CRUISE, 0.0
    want = 6.0 + 1.2 * speed
    accel = max(-3.0, min(1.5, 0.3 * (gap - want) - 0.8 * closing))
    return (SLOW_DOWN if gap < want or (closing > 0 and gap / closing < 4.0) else CRUISE), accel


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--connect", required=True)
    ap.add_argument("--run-id", required=True)
    ap.add_argument("--vehicle", type=int, required=True)
    ap.add_argument("--idle-s", type=float, default=30.0)
    args = ap.parse_args()
    prefix, vid = f"tricod/{args.run_id}", args.vehicle

    conf = zenoh.Config()
    conf.insert_json5("mode", '"client"')
    conf.insert_json5("connect/endpoints", json.dumps([args.connect]))
    session = zenoh.open(conf)
    pub = session.declare_publisher(f"{prefix}/agent/{vid}/proposal")
    state = {"seq": 0, "sent": 0, "last": None, "tick_at": time.time()}
    done = threading.Event()
    lock = threading.Lock()

    def on_obs(sample):
        msg = json.loads(sample.payload.to_bytes())
        if msg.get("type") != "LocalObs" or msg.get("vid") != vid:
            return
        with lock:
            state["tick_at"] = time.time()
            key = (msg["episode"], msg["step"])
            last = state["last"]
            if last is not None and key < last[0]:
                return  # a past tick that came late
            if last is None or key != last[0]:  # (a retransmitted tick gets the same proposal again)
                probs, accel = decide(msg["obs"])
                state["seq"] += 1
                proposal = {"type": "Proposal", "v": 1, "seq": state["seq"], "t_send": time.time(),
                            "episode": msg["episode"], "step": msg["step"], "vid": vid, "kind": "probs",
                            "probs": probs, "accel": accel, "policy": "external-rule"}
                state["last"] = (key, json.dumps(proposal))
            pub.put(state["last"][1])
            state["sent"] += 1

    def on_stream_end(sample):
        msg = json.loads(sample.payload.to_bytes())
        if msg.get("type") == "StreamEnd" and msg.get("source", "").startswith("world"):
            done.set()

    subs = [session.declare_subscriber(f"{prefix}/world/obs/{vid}", on_obs),
            session.declare_subscriber(f"{prefix}/streams/world/**", on_stream_end)]
    token = session.liveliness().declare_token(f"{prefix}/alive/agent/{vid}")
    while not done.wait(0.2):
        if time.time() - state["tick_at"] > args.idle_s:
            break
    token.undeclare()
    for s in subs:
        s.undeclare()
    session.close()
    ours = sorted(m for m in sys.modules if m.split(".")[0] in ("bench", "agents", "world", "dashboards"))
    print(json.dumps({"proposals": state["sent"], "project_modules": ours}), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
