"""docker-compose.yml agrees with the code: services, image, ports, and every variable read."""

from __future__ import annotations

from pathlib import Path

import yaml

from server.settings import Settings

ROOT = Path(__file__).resolve().parents[2]


def _compose() -> dict:
    return yaml.safe_load((ROOT / "docker-compose.yml").read_text())


def _env_names() -> set[str]:
    """Environment variable names the Settings class reads."""
    names = set()
    for name, field in Settings.model_fields.items():
        alias = field.validation_alias
        if alias is not None and hasattr(alias, "choices"):
            names |= {str(c) for c in alias.choices}
        else:
            names.add(f"CENAV_{name.upper()}")
    return names


def test_compose_has_the_stack_services_with_health_checks_volumes_and_shm() -> None:
    c = _compose()
    assert {"postgres", "mlflow", "ray-head", "ray-worker", "api"} <= set(c["services"])
    for name in ("postgres", "mlflow", "ray-head", "api"):
        assert "healthcheck" in c["services"][name], name
    for name in ("ray-head", "ray-worker", "api"):
        assert c["services"][name]["shm_size"], name
    assert {"pgdata", "mlflow-artifacts", "jobs"} <= set(c["volumes"])
    assert c["services"]["postgres"]["image"].startswith("postgres")
    built = [s for s in c["services"].values() if s.get("image") == "cenav:latest"]
    assert len(built) == 4 and (ROOT / "Dockerfile").exists()


def test_every_cenav_variable_in_compose_is_a_settings_field_and_the_token_is_set() -> None:
    known = _env_names()
    for name, svc in _compose()["services"].items():
        env = svc.get("environment") or {}
        for var in env:
            if var.startswith("CENAV_") or var == "RAY_ADDRESS":
                assert var in known, f"{name}: {var} is not read by server.settings.Settings"
    api_env = _compose()["services"]["api"]["environment"]
    assert api_env["CENAV_API_TOKEN"]
    assert api_env["RAY_ADDRESS"].startswith("ray-head:")
    assert api_env["CENAV_DATABASE_URL"].startswith("postgresql")


def test_compose_ports_match_the_settings_defaults() -> None:
    s = Settings()
    ports = _compose()["services"]["api"]["ports"]
    assert f"127.0.0.1:{s.port}:{s.port}" in ports and f"127.0.0.1:{s.viewer_port}:{s.viewer_port}" in ports
    assert _compose()["services"]["mlflow"]["ports"] == [f"127.0.0.1:{s.mlflow_port}:5000"]
    api_env = _compose()["services"]["api"]["environment"]
    assert int(api_env["CENAV_PORT"]) == s.port and int(api_env["CENAV_VIEWER_PORT"]) == s.viewer_port


def test_ray_stays_on_the_private_network_and_published_ports_are_loopback_only() -> None:
    services = _compose()["services"]
    for name in ("ray-head", "ray-worker"):
        assert "ports" not in services[name], f"{name} publishes Ray ports to the host"
    for name, svc in services.items():
        for mapping in svc.get("ports") or []:
            assert str(mapping).startswith("127.0.0.1:"), f"{name} publishes {mapping} beyond loopback"
