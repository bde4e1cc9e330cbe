"""One vocabulary: the library's registries, the API's enums, the CLI's help and the dashboard
all take their names from `cenav.vocabulary`, and nothing else lists them."""

from __future__ import annotations

import re
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest
import typer
from fastapi.testclient import TestClient

from cenav import vocabulary as vocab

ROOT = Path(__file__).resolve().parents[2]
JS_DIR = ROOT / "web" / "static" / "js"


@pytest.fixture
def client(tmp_path: Path) -> Iterator[TestClient]:
    """The app without a dispatcher, addressed as 127.0.0.1 (an allowed Host)."""
    from server.app import create_app
    from server.settings import Settings

    settings = Settings(data_dir=tmp_path / "data", dispatch=False, api_token=None, mlflow_uri="http://127.0.0.1:9")
    with TestClient(create_app(settings), base_url="http://127.0.0.1") as c:
        yield c


def test_the_vocabulary_imports_neither_torch_nor_numpy() -> None:
    code = ("import sys, cenav.vocabulary, server.schemas; "
            "print(sorted(m for m in ('torch', 'numpy') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT)
    assert out.stdout.strip() == "[]"


def test_the_method_registries_are_keyed_by_the_vocabulary() -> None:
    from cenav.embodiments.profiles import BUILTIN_ORDER, PROFILE_DIR
    from cenav.eval.suite import SUITES
    from cenav.expert.dataset import WEIGHTINGS
    from cenav.expert.generate import PRESETS
    from cenav.expert.pretrain import TRAIN_STEPS
    from cenav.models.expert import EXPERT_KINDS
    from cenav.rl.variants import VARIANTS

    assert tuple(VARIANTS) == vocab.VARIANTS
    assert {n: v.expert_kind for n, v in VARIANTS.items()} == dict(vocab.VARIANT_EXPERT)
    assert set(vocab.VARIANT_EXPERT.values()) - {None} <= set(vocab.EXPERT_KINDS)
    assert tuple(EXPERT_KINDS) == vocab.EXPERT_KINDS
    assert set(PRESETS) == set(vocab.PRESETS) == set(TRAIN_STEPS)
    assert WEIGHTINGS == vocab.WEIGHTINGS
    assert set(SUITES) == set(vocab.SUITES)
    assert tuple(BUILTIN_ORDER) == vocab.ROBOTS
    assert {p.stem for p in PROFILE_DIR.glob("*.yaml")} == set(vocab.ROBOTS)


def test_the_service_tables_and_kinds_are_the_vocabulary() -> None:
    from server.db.models import FINAL_STATES, JOB_STATES
    from server.experiments import COLUMNS, PAPER, ROWS
    from server.planning import ENTRY_POINTS, EXPERT_OF_VARIANT

    assert set(ROWS) == set(COLUMNS) == set(PAPER) == set(vocab.TABLES)
    assert set(ENTRY_POINTS) | {"experiment"} == set(vocab.JOB_KINDS)
    assert tuple(JOB_STATES) == vocab.JOB_STATES
    assert set(FINAL_STATES) == set(vocab.FINAL_STATES)
    assert dict(EXPERT_OF_VARIANT) == dict(vocab.VARIANT_EXPERT)
    adapt_rows = {arg for rows in ROWS.values() for how, arg in (r[1] for r in rows) if how == "adapt"}
    assert adapt_rows <= set(vocab.VARIANTS)


def _enum(schema: dict, model: str, field: str) -> list[str]:
    """The names a field takes (of its non-null branch when it may be null)."""
    prop = schema["components"]["schemas"][model]["properties"][field]
    (names,) = [b["enum"] for b in prop.get("anyOf", [prop]) if "enum" in b]
    return names


def test_the_api_schema_enums_equal_the_vocabulary(client: TestClient) -> None:
    schema = client.get("/openapi.json").json()
    assert _enum(schema, "AdaptSpec", "variant") == list(vocab.VARIANTS)
    assert _enum(schema, "PretrainSpec", "expert") == list(vocab.EXPERT_KINDS)
    assert _enum(schema, "PretrainSpec", "preset") == list(vocab.PRESETS)
    assert _enum(schema, "PretrainSpec", "weighting") == list(vocab.WEIGHTINGS)
    assert _enum(schema, "EvaluateSpec", "suite") == list(vocab.SUITES)
    assert _enum(schema, "ExperimentSpec", "table") == list(vocab.TABLES)
    assert _enum(schema, "JobPublic", "state") == list(vocab.JOB_STATES)
    mapping = schema["paths"]["/api/jobs"]["post"]["requestBody"]["content"]["application/json"]["schema"]
    assert set(mapping["discriminator"]["mapping"]) == set(vocab.JOB_KINDS)
    table_param = next(p for p in schema["paths"]["/api/results"]["get"]["parameters"] if p["name"] == "table")
    assert table_param["schema"]["enum"] == list(vocab.TABLES)


def test_get_api_vocabulary_returns_every_list(client: TestClient) -> None:
    resp = client.get("/api/vocabulary")
    assert resp.status_code == 200
    assert resp.json() == vocab.as_dict()
    assert "diffusion" in resp.json()["policies"]


def test_a_name_outside_the_vocabulary_is_refused_naming_the_field(client: TestClient) -> None:
    resp = client.post("/api/jobs", json={"kind": "evaluate", "spec": {"robot": "go2", "suite": "nope"}})
    assert resp.status_code == 422
    assert resp.json()["detail"][0]["loc"][-1] == "suite"


def _option_help(command: str, option: str) -> str:
    from cenav.cli.main import _app

    group = typer.main.get_command(_app)
    cmd = group
    for part in command.split():
        cmd = cmd.commands[part]  # type: ignore[attr-defined]
    return next(p.help for p in cmd.params if p.name == option)


@pytest.mark.parametrize(("command", "option", "names"), [
    ("submit adapt", "variant", vocab.VARIANTS),
    ("adapt", "variant", vocab.VARIANTS),
    ("submit pretrain", "preset", vocab.PRESETS),
    ("submit pretrain", "expert", vocab.EXPERT_KINDS),
    ("pretrain", "preset", vocab.PRESETS),
    ("pretrain", "expert", vocab.EXPERT_KINDS),
    ("submit pretrain", "weighting", vocab.WEIGHTINGS),
    ("pretrain", "weighting", vocab.WEIGHTINGS),
    ("submit eval", "suite", vocab.SUITES),
    ("submit eval", "policy", vocab.POLICIES),
    ("eval", "suite", vocab.SUITES),
    ("submit experiment", "table", vocab.TABLES),
    ("results", "table", vocab.TABLES),
    ("jobs", "kind", vocab.JOB_KINDS),
    ("jobs", "state", vocab.JOB_STATES),
])
def test_cli_help_lists_the_vocabulary(command: str, option: str, names: tuple[str, ...]) -> None:
    assert vocab.choices(names) in _option_help(command, option)


_STRING = r"""\s*["'][^"']*["']\s*"""
_STRING_ARRAY = re.compile(rf"\[(?:{_STRING},)*{_STRING},?\s*\]")  # ["a", "b", ...]


def _array_literals(source: str) -> list[list[str]]:
    """The strings of every JS array literal made of string literals only."""
    return [re.findall(r"""["']([^"']*)["']""", m.group(0)) for m in _STRING_ARRAY.finditer(source)]


def test_the_array_scan_finds_a_hard_coded_list() -> None:
    assert _array_literals('const X = ["cenav", "pure-rl"];\nf(["a", x]);') == [["cenav", "pure-rl"]]


def test_no_dashboard_module_hard_codes_a_name_list() -> None:
    lists = [vocab.VARIANTS, vocab.EXPERT_KINDS, vocab.PRESETS, vocab.SUITES, vocab.TABLES,
             vocab.POLICIES, vocab.JOB_KINDS, vocab.JOB_STATES, vocab.FINAL_STATES]
    for path in sorted(JS_DIR.glob("*.js")):
        for literal in _array_literals(path.read_text()):
            for names in lists:
                hits = set(literal) & set(names)
                assert len(hits) < 2, f"{path.name} hard-codes {sorted(hits)}; read GET /api/vocabulary"
    validate = (JS_DIR / "validate.js").read_text()
    for name in {*vocab.VARIANTS, *vocab.EXPERT_KINDS, *vocab.PRESETS, *vocab.SUITES, *vocab.TABLES,
                 *vocab.POLICIES}:
        assert f'"{name}"' not in validate, f"validate.js names {name!r}"
