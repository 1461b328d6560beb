"""The file readers' fuzzing corpora (benchmarks/fuzz_files.py, coverage-guided with atheris;
docs/faults.md, "Fuzzing file readers") replayed: every input the fuzzer kept for new
coverage, minimised (libFuzzer's merge), must end as when it was found: the params loader,
the tank readers (markers, tracking export, pose CSV, DeepLabCut and SLEAP CSV), the tank
summaries and the optimize checkpoints each return or refuse in one line."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
CORPORA = REPO / "benchmarks" / "corpus"
TARGETS = ("params", "tank", "summary", "checkpoint")


@pytest.mark.parametrize("target", TARGETS)
def test_the_corpus_is_there(target):
    assert len([p for p in (CORPORA / target).iterdir() if p.is_file()]) >= 20


@pytest.mark.parametrize("target", TARGETS)
def test_replaying_the_corpus_finds_nothing(tmp_path, target):
    proc = subprocess.run(
        [
            sys.executable,
            str(REPO / "benchmarks" / "fuzz_files.py"),
            target,
            "--replay",
            str(CORPORA / target),
            "--crash-dir",
            str(tmp_path / "findings"),
        ],
        capture_output=True,
        text=True,
        cwd=REPO,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "no finding" in proc.stdout


def test_a_finding_stops_the_replay(tmp_path):
    """The replay can fail: an input the oracle refuses is reported with its file."""
    sys.path.insert(0, str(REPO / "benchmarks"))
    import fuzz_files

    def broken(path):
        raise fuzz_files.Finding("planted")

    target = fuzz_files.Target("planted", (), fuzz_files.build_summary, broken)
    corpus = tmp_path / "corpus"
    corpus.mkdir()
    (corpus / "one").write_bytes(b"\x00" * 8)
    assert fuzz_files.replay(target, tmp_path / "case", corpus) == 1
