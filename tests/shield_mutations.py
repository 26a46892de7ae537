"""Every term of the shield guarded by a test: each named patch below removes one term, and the shield's tests must
then fail.  Run before a release (about 3 minutes a patch: each copy compiles the twin kernels afresh):

    python tests/shield_mutations.py [--only NAME,...]

Each patch is applied to a copy of the tracked tree (the working tree is never touched) and the tests of the shield
(``SUITE``, a part of the fast suite: if they fail, the fast suite fails) run on the copy.  Exit 1 if any patch
leaves them passing, with its name.  ``tests/test_shield_mutations.py`` checks that every patch still applies.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
KERNEL = "agents/tricod/twin_kernel.py"
SUITE = ["tests/world/test_shield.py", "tests/agents/test_reform.py", "tests/bench/test_shield_episodes.py"]

PATCHES = {  # name -> (file, the source as it is, the source without the term)
    "lead: the lanes the body overlaps": (KERNEL, """    for ln in range(min(lo, tl[i]), max(hi, tl[i]) + 1):
        if ln != tl[i] and (ln < lo or ln > hi):
            continue""", """    for ln in range(tl[i], tl[i] + 1):"""),
    "lead: the target lane": (KERNEL, """    for ln in range(min(lo, tl[i]), max(hi, tl[i]) + 1):
        if ln != tl[i] and (ln < lo or ln > hi):
            continue""", """    for ln in range(lo, hi + 1):"""),
    "rear: the target lane behind a lane change": (
        KERNEL, "            d = min(d, _rear_margin(i, r, x, v, kind, length, sp))", "            pass"),
    "standing bodies reaching into the path": (
        KERNEL, "        if j != i and x[j] > x[i] and (kind[j] == KIND_STATIC",
        "        if False and j != i and x[j] > x[i] and (kind[j] == KIND_STATIC"),
    "stopping distance to the leader": (KERNEL, """        need = _closing(v[i], v_lead, sp[P_RHO_HDV], sp[P_B_CAV], sp[P_B_HDV])
    return gap - need * sp[P_STOPPING] - sp[P_DMIN]""", """        need = _closing(v[i], v_lead, sp[P_RHO_HDV], sp[P_B_CAV], sp[P_B_HDV])
    return gap - sp[P_DMIN]"""),
    "an HDV ahead may brake within the step": (
        KERNEL, "        v_lead = max(v[f] - max(acc[f] + sp[P_B_HDV], 0.0) * dt, 0.0)", "        pass"),
    "a broken vehicle's known deceleration": (
        KERNEL, "        b_l = brake_dec[f] if brake_dec[f] > 0 else sp[P_B_CAV]", "        b_l = sp[P_B_CAV]"),
    "the emergency brake": ("agents/tricod/projection.py", "((opts != BRAKE) | shield.emergency_brake)",
                            "((opts != BRAKE) | False)"),
}


def apply(tree: Path, name: str) -> None:
    file, old, new = PATCHES[name]
    text = (tree / file).read_text()
    if text.count(old) != 1:
        raise SystemExit(f"patch {name!r}: its source is not once in {file} (the code changed: update the patch)")
    (tree / file).write_text(text.replace(old, new))


def tracked_copy(dest: Path) -> None:
    files = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True).stdout.split()
    for f in files:
        src = ROOT / f
        if src.is_file():
            (dest / f).parent.mkdir(parents=True, exist_ok=True)
            (dest / f).write_bytes(src.read_bytes())


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--only", default=None, help="comma-separated patch names")
    args = ap.parse_args(argv)
    names = args.only.split(",") if args.only else list(PATCHES)
    survived = []
    for name in names:
        with tempfile.TemporaryDirectory() as d:
            tree = Path(d)
            tracked_copy(tree)
            apply(tree, name)
            t0 = time.time()
            r = subprocess.run([sys.executable, "-m", "pytest", "-q", "-x", "-p", "no:cacheprovider", *SUITE],
                               cwd=tree, env=dict(os.environ, PYTHONPATH=str(tree)), capture_output=True, text=True)
            killed = r.returncode != 0
            print(f"{'killed  ' if killed else 'SURVIVED'} {name} ({time.time() - t0:.0f} s)"
                  + ("" if killed else ": the shield's tests pass without this term"), flush=True)
            if not killed:
                survived.append(name)
    return 1 if survived else 0


if __name__ == "__main__":
    sys.exit(main())
