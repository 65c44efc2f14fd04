"""The public assets the tests import (tests/assets): each travels with its source and licence in a
SOURCE.md beside it, whose sha256 line is the file's own, so a changed or swapped file is caught."""
import hashlib
import os
import re

import pytest

from tests.data import ROOT

FOLDER = os.path.join(ROOT, "tests", "assets")


@pytest.mark.parametrize("name", sorted(os.listdir(FOLDER)))
def test_each_asset_names_its_source_and_licence_and_is_that_file(name):
    source = open(os.path.join(FOLDER, name, "SOURCE.md"), encoding="utf-8").read()
    assert re.search(r"licen[cs]e", source, re.IGNORECASE)
    digests = set(re.findall(r"^sha256 ([0-9a-f]{64})$", source, re.MULTILINE))
    files = [f for f in os.listdir(os.path.join(FOLDER, name)) if f != "SOURCE.md"]
    assert files
    for f in files:
        with open(os.path.join(FOLDER, name, f), "rb") as data:
            assert hashlib.sha256(data.read()).hexdigest() in digests, f"{name}/{f} is not the file SOURCE.md names"
