"""The `posture` command as a user meets it: summaries, result records, and one-line errors with exit code 2."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from harness.cli import main


def test_solve_writes_record_and_model(tmp_path, capsys):
    out = tmp_path / "r.json"
    xml = tmp_path / "scene.xml"
    rc = main(["solve", "--target", "right_index_tip=0.45,-0.2,0.35", "--json", str(out), "--save-model", str(xml)])
    assert rc == 0
    assert "status: converged" in capsys.readouterr().out
    rec = json.loads(out.read_text())
    assert rec["status"] == "converged" and len(rec["q"]) == 35
    assert rec["model_xml"] == str(xml) and xml.exists()
    for key in (
        "objective",
        "targets",
        "rounds",
        "constraints_final",
        "constraints_possible",
        "obstacle_spheres",
        "body_spheres",
        "min_clearance_m",
        "runtime_s",
        "per_round",
        "message",
        "method",
        "case",
    ):
        assert key in rec


@pytest.mark.parametrize(
    "target, needle",
    [
        ("right_index_tip=nan,0,0", "not finite"),
        ("nose=0.4,0,0.3", "unknown site 'nose'"),
        ("right_index_tip=0.4,0.3", "SITE=X,Y,Z"),
        ("right_index_tip=a,b,c", "not a number"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(target, needle):
    proc = subprocess.run(
        [sys.executable, "-m", "harness.cli", "solve", "--target", target], capture_output=True, text=True
    )
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0]


def test_reproduce_one_case_writes_tables_records_and_the_nearby_section(tmp_path, capsys):
    assert main(["reproduce", "--case", "cab-wheel", "--repeats", "1", "--nearby", "2", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "## Test case 1: cab-wheel" in out and "## Nearby problems" in out
    report = (tmp_path / "reproduce.md").read_text()
    assert "| cab-wheel | 2 | 0.5 |" in report
    summary = json.loads((tmp_path / "reproduce.json").read_text())
    assert summary["cab-wheel"]["multi-run"]["status"] == "converged"
    (nearby,) = summary["nearby"]
    assert nearby["case"] == "cab-wheel" and len(nearby["times_s"]) == 2
    for method in ("none", "basic", "multi-run"):
        assert (tmp_path / f"cab-wheel_{method}.json").exists() and (tmp_path / f"cab-wheel_{method}.mcap").exists()
    assert (tmp_path / "cab-wheel.png").stat().st_size > 10_000
