"""The bag-writing benchmark runs and prints its figures (small, no timing assertion)."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

BENCH = Path(__file__).resolve().parents[1] / "benchmarks" / "bench_bag_write.py"


def test_bench_bag_write_smoke(tmp_path, capsys):
    spec = importlib.util.spec_from_file_location("bench_bag_write", BENCH)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    out_json = tmp_path / "bench.json"
    module.main(["--messages", "1200", "--repeat", "1", "--json", str(out_json)])
    out = capsys.readouterr().out
    assert "plain mcap writer" in out and "ucika BagWriter" in out and "ratio ours/plain" in out
    figures = json.loads(out_json.read_text())
    assert figures["messages"] == 1200 and figures["ratio"] > 0
