"""``scenarios --markdown FILE`` and ``bench --markdown FILE`` write docs/RESULTS.md and docs/BENCHMARKS.md.

Each run writes its own section (headed by the command, the machine and the date), replaces that
section on a re-run and keeps the others; a file that is not a generated document is refused in one
line before the run starts, and left as it was.
"""

from __future__ import annotations

import importlib.util
import re
from pathlib import Path

import pytest

from skid_monitor.cli import main
from skid_monitor.io.generated_docs import cpu_model

needs_sim = pytest.mark.skipif(importlib.util.find_spec("vehiclemodels") is None,
                               reason="scenarios needs the sim extra (commonroad-vehicle-models)")

ONE = ["scenarios", "--only", "power_oversteer_mu0.4", "--sim", "std"]


def _sections(text: str) -> list[str]:
    return re.findall(r"<!-- generated: (.+?) -->", text)


@needs_sim
def test_scenarios_markdown_writes_and_replaces_its_own_section(tmp_path: Path, capsys) -> None:
    doc = tmp_path / "RESULTS.md"
    assert main([*ONE, "--markdown", str(doc)]) == 0
    first = doc.read_text(encoding="utf-8")
    assert first.startswith("# Results\n")
    assert _sections(first) == ["scenarios --only power_oversteer_mu0.4"]
    assert f"Written by `skid-monitor scenarios --only power_oversteer_mu0.4 --markdown {doc}` on " in first
    assert f"- machine: {cpu_model()}, " in first
    summary = [line for line in first.splitlines() if line.startswith("| skids flagged (recall) |")]
    assert summary and summary[0].split("|")[2].strip() == "1/1", summary  # the one skid, flagged

    # a variant (--set) is a section of its own; the first stays as it was
    assert main([*ONE, "--set", "monitor.gate=none", "--markdown", str(doc)]) == 0
    second = doc.read_text(encoding="utf-8")
    assert _sections(second) == ["scenarios --only power_oversteer_mu0.4",
                                 "scenarios --set monitor.gate=none --only power_oversteer_mu0.4"]
    assert second.startswith(first.rstrip("\n"))

    # the same command again replaces its section: no duplicate, the variant kept
    assert main([*ONE, "--markdown", str(doc)]) == 0
    third = doc.read_text(encoding="utf-8")
    assert _sections(third) == _sections(second)
    assert third.count("Written by `skid-monitor scenarios --only power_oversteer_mu0.4 --markdown") == 1
    capsys.readouterr()


@needs_sim
def test_a_document_not_generated_is_refused_before_the_run(tmp_path: Path, capsys) -> None:
    doc = tmp_path / "notes.md"
    doc.write_text("my own notes, typed by hand\n", encoding="utf-8")
    assert main([*ONE, "--markdown", str(doc)]) == 2
    err = capsys.readouterr()
    assert "not a generated document" in err.err and len(err.err.strip().splitlines()) == 1
    assert "scenarios" not in err.out  # refused before simulating: no table printed
    assert doc.read_text(encoding="utf-8") == "my own notes, typed by hand\n"
    assert main([*ONE, "--markdown", str(tmp_path / "missing" / "R.md")]) == 2
    assert "no directory" in capsys.readouterr().err


def test_bench_markdown_writes_the_benchmarks_document(tmp_path: Path, capsys) -> None:
    doc = tmp_path / "BENCHMARKS.md"
    assert main(["bench", "--quick", "--only", "model", "--markdown", str(doc)]) == 0
    text = doc.read_text(encoding="utf-8")
    assert text.startswith("# Benchmarks\n") and _sections(text) == ["bench"]
    assert f"Written by `skid-monitor bench --quick --only model --markdown {doc}` on " in text
    assert re.search(r"load average [\d.]+ at the start and [\d.]+ at the end", text)
    assert "A smoke run" in text  # --quick says so in the document itself
    rows = [line for line in text.splitlines() if line.startswith("| model | ")]
    assert any("v_xstab scalar (StabilitySolver), median" in r for r in rows), rows
    assert "| area | figure | value |" in text
    capsys.readouterr()
