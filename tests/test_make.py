"""docs/corpus/Makefile, run by real GNU make on a copy of the corpus (issue 17): `-MD` depfiles
make `make -j2` rebuild exactly the files whose inputs changed, and nothing else."""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

from conftest import ROOT

CORPUS = ROOT / "docs" / "corpus"
SIGNS = sorted(p.stem for p in (CORPUS / "signs").glob("*.azee"))
AZEEC = f"{sys.executable} -m azeec"

pytestmark = pytest.mark.skipif(shutil.which("make") is None, reason="GNU make is not installed (.ci/run installs it)")


@pytest.fixture
def corpus(tmp_path):
    shutil.copytree(CORPUS, tmp_path / "corpus")
    return tmp_path / "corpus"


def make(folder: Path, *targets: str) -> tuple[list[str], str]:
    """Run make; (the signs azeec compiled, one per run, in no set order; make's own output)."""
    done = subprocess.run(["make", "-j2", f"AZEEC={AZEEC}", *targets], cwd=folder, capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, done.stdout + done.stderr
    runs = [line for line in done.stdout.splitlines() if "-m azeec compile" in line]
    return sorted(Path(line.split(" compile ")[1].split()[0]).stem for line in runs), done.stdout


def settle(folder: Path) -> None:
    """Every file a little in the past, each output newer than every input: a change made
    next is newer than any output, whatever the file system's clock granularity."""
    now = time.time()
    for path in folder.rglob("*"):
        if path.is_file():
            age = 50 if path.parent.name == "out" else 100
            os.utime(path, (now - age, now - age))


def test_make_builds_each_file_once_and_then_only_what_changed(corpus):
    built, _ = make(corpus)
    assert built == SIGNS and len(SIGNS) == 3
    for sign in SIGNS:
        assert (corpus / "out" / f"{sign}.glb").stat().st_size > 100_000
        assert (corpus / "out" / f"{sign}.d").read_text().startswith(f"out/{sign}.glb: \\\n  signs/{sign}.azee")
    built, shown = make(corpus)
    assert built == [] and "Nothing to be done" in shown

    settle(corpus)
    assert make(corpus)[0] == []
    os.utime(corpus / "signs" / "worried-cat.azee")
    assert make(corpus)[0] == ["worried-cat"]

    settle(corpus)
    os.utime(corpus / "lexicon" / "coast.toml")       # given to one file only
    assert make(corpus)[0] == ["calm-lighthouse"]

    settle(corpus)
    os.utime(corpus / "rules" / "worry.azee")         # given to every file
    assert make(corpus)[0] == SIGNS
    assert make(corpus)[0] == []


def test_a_deleted_rules_file_rebuilds_its_dependents_instead_of_stopping_make(corpus):
    make(corpus)
    settle(corpus)
    (corpus / "rules" / "worry.azee").unlink()
    cat = corpus / "signs" / "worried-cat.azee"
    cat.write_text(cat.read_text().replace("my-worry", "with-worry"))     # no longer needs it
    built, _ = make(corpus)
    assert built == SIGNS                               # each had read it: each is rebuilt
    assert "rules/worry.azee" not in (corpus / "out" / "big-house.d").read_text()
    assert make(corpus)[0] == []


def test_the_batch_target_compiles_the_corpus_in_one_run(corpus):
    done = subprocess.run(["make", f"AZEEC={AZEEC}", "batch"], cwd=corpus, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stdout + done.stderr
    assert sum("-m azeec compile" in line for line in done.stdout.splitlines()) == 1
    assert f"azeec: {len(SIGNS)} files: {len(SIGNS)} compiled, 0 failed, 0 warnings;" in done.stdout
    assert sorted(p.name for p in (corpus / "out").iterdir()) == sorted(
        f"{s}.{suffix}" for s in SIGNS for suffix in ("d", "glb"))
    assert make(corpus)[0] == []                        # its depfiles serve the per-file rules too
