"""Same bytes as the commit the house step starts from (issue 16): bench/same_bytes.py runs
azeec's command line from that commit and from this checkout on every example, mode,
command and diagnostic, and finds no difference. Opt-in (AZEEC_SAME_BYTES=1, `make
same-bytes` runs the script itself): after the house step, later issues change bytes on purpose."""
from __future__ import annotations

import os
import re
import subprocess
import sys

import pytest

from conftest import ROOT

BASE = os.environ.get("AZEEC_SAME_BYTES_BASE", "3e8f45a")


@pytest.mark.skipif(os.environ.get("AZEEC_SAME_BYTES") != "1",
                    reason="same bytes as the base commit: AZEEC_SAME_BYTES=1 (or `make same-bytes`)")
def test_every_case_gives_the_same_bytes_as_the_base_commit():
    proc = subprocess.run([sys.executable, str(ROOT / "bench" / "same_bytes.py"), "--base", BASE],
                          capture_output=True, text=True, timeout=3600)
    families = dict(re.findall(r"^(\S+) +(\d+) +\d+$", proc.stdout, re.M))
    total = re.search(r"^total +(\d+) +(\d+) +\((\d+) output files compared\)$", proc.stdout, re.M)
    assert total, proc.stdout[-3000:] + proc.stderr[-3000:]
    cases, differing, outputs = map(int, total.groups())
    assert differing == 0 and proc.returncode == 0, proc.stdout[-6000:]
    for family in ("compile", "commands", "library", "avatars", "mutations", "known-bad"):
        assert int(families.get(family, 0)) > 0, f"no {family} case ran:\n{proc.stdout[-3000:]}"
    assert cases >= 1000 and outputs >= 300, proc.stdout[-3000:]
