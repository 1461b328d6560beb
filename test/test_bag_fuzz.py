"""Fuzz the reader: cut or mutated MCAP bytes and metadata.yaml never escape as anything
but a BagError (small, bounded examples so it stays fast)."""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ucika_ros.bag import BagError, open_bag, repair
from test_bag_writer import write_sample

_BASE = Path(tempfile.mkdtemp(prefix="ucika_bag_fuzz_"))
BAG = write_sample(_BASE / "fuzz", n=15, params=None, chunk_size=600)
DATA = (BAG / "fuzz_0.mcap").read_bytes()
META = (BAG / "metadata.yaml").read_text()
FUZZ = settings(max_examples=60, deadline=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


def read_everything(path: Path) -> int:
    """What the CLI does with a bag: open, list topics, decode every message."""
    try:
        bag = open_bag(path)
        _ = (bag.topics, bag.parameters, bag.compression, bag.size)
        return sum(1 for _ in bag.decoded())
    except BagError as err:
        assert str(err) and "\n" not in str(err)
        return -1


@FUZZ
@given(cut=st.integers(min_value=0, max_value=len(DATA)),
       flips=st.lists(st.tuples(st.integers(0, len(DATA) - 1), st.integers(1, 255)),
                      max_size=6))
def test_cut_and_mutated_mcap(cut, flips):
    data = bytearray(DATA[:cut] if cut < len(DATA) else DATA)
    for offset, xor in flips:
        if offset < len(data):
            data[offset] ^= xor
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "x.mcap"
        path.write_bytes(bytes(data))
        n = read_everything(path)
        assert n <= 30
        if not flips and cut >= len(DATA):
            assert n == 30
        try:
            report = repair(path)
        except BagError:
            return
        assert open_bag(report.output).message_count == report.messages


@FUZZ
@given(st.one_of(
    st.text(max_size=200),
    st.builds(lambda a, b, r: META[:a] + r + META[b:],
              st.integers(0, len(META)), st.integers(0, len(META)), st.text(max_size=30))))
def test_mutated_metadata_yaml(text):
    with tempfile.TemporaryDirectory() as tmp:
        bag = Path(tmp) / "fuzz"
        shutil.copytree(BAG, bag)
        (bag / "metadata.yaml").write_text(text)
        read_everything(bag)


def teardown_module(module):
    shutil.rmtree(_BASE, ignore_errors=True)


@pytest.mark.parametrize("cut", range(0, len(DATA), max(1, len(DATA) // 40)))
def test_every_cut_position_is_readable_or_a_clear_error(cut, tmp_path):
    path = tmp_path / "c.mcap"
    path.write_bytes(DATA[:cut])
    assert read_everything(path) <= 30
