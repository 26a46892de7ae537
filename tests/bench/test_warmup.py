"""``bench warmup``: the numba kernels compiled into their disk cache, so that a later process only loads them."""

import os
import subprocess
import sys

import pytest


def warmup(env=None) -> list[str]:
    res = subprocess.run([sys.executable, "-m", "bench.cli", "warmup"], capture_output=True, text=True,
                         timeout=600, env=env)
    assert res.returncode == 0, res.stderr
    lines = res.stdout.splitlines()
    assert [ln.split(" kernels ")[0] for ln in lines] == ["bench warmup: twin world", "bench warmup: Level-K look-ahead"]
    return lines


def test_after_warmup_a_new_process_loads_every_kernel_from_the_cache():
    warmup()  # compiles where the cache is cold (the first test of a fresh checkout), else loads
    assert all("loaded from the cache" in ln for ln in warmup())


@pytest.mark.slow
def test_warmup_compiles_into_an_empty_cache_then_loads(tmp_path):
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path))
    assert all(" compiled in " in ln for ln in warmup(env))
    assert all("loaded from the cache" in ln and str(tmp_path) in ln for ln in warmup(env))
