import itertools

import pytest

_ports = itertools.count(17450)


@pytest.fixture
def endpoint():
    return f"tcp/127.0.0.1:{next(_ports)}"
