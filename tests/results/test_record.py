"""A results file round-trips, and a malformed one is refused naming the file and the field."""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Callable
from pathlib import Path

import pytest

from cenav.errors import ConfigError
from cenav.results.record import CurvePoint, ResultRecord, load_records, method_of, time_to_fraction


def test_a_record_round_trips_through_its_file(make: Callable[..., ResultRecord], tmp_path: Path) -> None:
    rec = make("cenav", (0.9, 0.5, 0.2, 0.1), seed=2)
    path = rec.save(tmp_path / "a" / "r.json")
    back = ResultRecord.load(path)
    assert back == rec
    assert back.to_json() == rec.to_json()
    data = json.loads(path.read_text())
    assert data["format"] == "cenav-result" and data["format_version"] == 1
    assert data["ett_h"] == pytest.approx(0.5) and data["ett_s"] == 1800.0
    assert data["msr"] == pytest.approx(0.425)  # (0.9 + 0.5 + 0.2 + 0.1) / 4
    assert data["curve"][1] == {"time_s": 1800.0, "iteration": 30, "sr": 0.4}
    assert path.read_text() == rec.dumps()  # one canonical text: re-exports diff cleanly


def test_time_to_90_is_the_first_validation_point_at_90_percent_of_the_last() -> None:
    curve = [CurvePoint(100.0, 1, 0.1), CurvePoint(200.0, 2, 0.46), CurvePoint(300.0, 3, 0.3), CurvePoint(400.0, 4, 0.5)]
    assert time_to_fraction(curve) == 200.0  # 0.46 >= 0.9 * 0.5 = 0.45, the first such point
    assert time_to_fraction(curve, 1.0) == 400.0
    assert time_to_fraction([]) is None


@pytest.mark.parametrize(("edit", "field", "why"), [
    (lambda d: d.pop("msr"), "msr", "missing"),
    (lambda d: d["levels"][2].update(sr=1.4), "levels[2].sr", "in [0, 1]"),
    (lambda d: d.update(format_version=7), "format_version", "version 1"),
    (lambda d: d.update(method="magic"), "method", "one of"),
    (lambda d: d["config"].update(seed="zero"), "config.seed", "integer"),
    (lambda d: d.update(msr=0.9), "msr", "not the mean"),
    (lambda d: d.update(ett_h=2.0), "ett_h", "does not match"),
    (lambda d: d["curve"].reverse(), "curve", "must not decrease"),
    (lambda d: d.update(time_to_90_s=5.0), "time_to_90_s", "does not match the curve"),
    (lambda d: d["expert"].update(sha256="xyz"), "expert.sha256", "hex"),
    (lambda d: d["suite"].pop("checksum"), "suite.checksum", "missing"),
    (lambda d: d["machine"].update(native_bf16="yes"), "machine.native_bf16", "true, false or null"),
    (lambda d: d["machine"].update(cpu=""), "machine.cpu", "non-empty string"),
])
def test_a_malformed_file_is_refused_naming_the_file_and_the_field(
        make: Callable[..., ResultRecord], tmp_path: Path, edit: Callable[[dict], object], field: str, why: str) -> None:
    data = make("cenav", (0.9, 0.5, 0.2, 0.1)).to_json()
    edit(data)
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(data))
    with pytest.raises(ConfigError) as exc:
        ResultRecord.load(path)
    assert str(exc.value).startswith(f"{path}: field '{field}': ") and why in str(exc.value), str(exc.value)


def test_a_file_that_is_not_json_is_refused_with_its_name(tmp_path: Path) -> None:
    path = tmp_path / "r.json"
    path.write_text('{"format": "cenav-result", ')
    with pytest.raises(ConfigError, match=r"r\.json: not a JSON file"):
        ResultRecord.load(path)


def test_a_folder_skips_other_json_and_refuses_one_job_in_two_files(
        make: Callable[..., ResultRecord], tmp_path: Path) -> None:
    rec = make("dwa", (0.6, 0.2, 0.0, 0.0))
    rec.save(tmp_path / "a.json")
    (tmp_path / "dwa_tuning").mkdir()
    (tmp_path / "dwa_tuning" / "go2.json").write_text('{"trials": []}')  # not a record
    assert [r for _, r in load_records(tmp_path)] == [rec]
    rec.save(tmp_path / "b.json")
    with pytest.raises(ConfigError, match=r"b\.json: job e-dwa-go2-0 is already in .*a\.json"):
        load_records(tmp_path)
    with pytest.raises(ConfigError, match="not a directory"):
        load_records(tmp_path / "missing")


@pytest.mark.parametrize("marker", ["SUPERSEDED.md", "SEPARATE.md"])
def test_a_folder_marked_superseded_or_separate_is_skipped_below_and_read_when_named(
        make: Callable[..., ResultRecord], tmp_path: Path, marker: str) -> None:
    today, old = make("cenav", (0.9, 0.6, 0.3, 0.2)), make("cenav", (0.8, 0.5, 0.2, 0.1), seed=1)
    today.save(tmp_path / "ablation" / "today.json")
    old.save(tmp_path / "first-release" / "ablation" / "old.json")
    assert [r for _, r in load_records(tmp_path)] == [today, old]  # unmarked: both, by path
    (tmp_path / "first-release" / marker).write_text("an earlier expert release, or another machine\n")
    assert [r for _, r in load_records(tmp_path)] == [today]
    assert [r for _, r in load_records(tmp_path / "first-release")] == [old]  # the folder itself
    assert [r for _, r in load_records(tmp_path / "first-release" / "ablation")] == [old]


def test_the_method_is_the_variant_else_the_policy_name() -> None:
    assert method_of("j123", "pure-rl") == "pure-rl"
    assert method_of("dwa", None) == "dwa"
    assert method_of("velflow", None) == method_of("ge-velflow", None) == "ge-velflow"
    assert method_of("ge-velflow-dagger", None) == "ge-velflow-dagger"  # its own row, not ge-velflow's
    assert method_of("/runs/x/expert.pt", None) is None


def test_the_machine_line_names_the_cpu_and_its_precision_where_recorded(
        make: Callable[..., ResultRecord], tmp_path: Path) -> None:
    old = make("cenav", (0.9, 0.5, 0.2, 0.1))
    assert old.machine.describe() == "2 cores, torch 2.13.0, cpu, 1 thread(s) per run"  # recorded before the CPU
    new = dataclasses.replace(old, machine=dataclasses.replace(old.machine, cpu="AMD EPYC", native_bf16=False))
    assert new.machine.describe() == "2 cores (AMD EPYC, fp32), torch 2.13.0, cpu, 1 thread(s) per run"
    assert ResultRecord.load(new.save(tmp_path / "r.json")) == new
