"""The shield's mutation script (tests/shield_mutations.py) still applies: each patch's source is in the code once."""

import importlib.util
from pathlib import Path

import pytest

spec = importlib.util.spec_from_file_location("shield_mutations", Path(__file__).parent / "shield_mutations.py")
mutations = importlib.util.module_from_spec(spec)
spec.loader.exec_module(mutations)


@pytest.mark.parametrize("name", list(mutations.PATCHES))
def test_every_patch_applies_to_the_code_once(name):
    file, old, new = mutations.PATCHES[name]
    text = (mutations.ROOT / file).read_text()
    assert text.count(old) == 1 and old != new, name
