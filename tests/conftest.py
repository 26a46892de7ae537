import itertools
import os
import socket
import sys
from pathlib import Path

import pytest

os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))


# each pytest process its own range (two test runs side by side must not share a router port)
_ports = itertools.count(17000 + (os.getpid() % 300) * 50)


def _free(port: int) -> bool:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        try:
            s.bind(("127.0.0.1", port))
        except OSError:
            return False
    return True


def free_endpoint() -> str:
    port = next(p for p in _ports if _free(p))
    return f"tcp/127.0.0.1:{port}"


@pytest.fixture
def endpoint():
    """A router endpoint on a free local port."""
    return free_endpoint()


@pytest.fixture(scope="session")
def new_endpoint():
    """For module-scoped fixtures: call it for a free endpoint."""
    return free_endpoint
