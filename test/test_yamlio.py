"""``yamlio.safe_load`` (libyaml's parser when present) reads every YAML file the package ships to
the values PyYAML's pure-Python safe loader gives, and refuses what it refuses."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from ipmc_fin_ros import yamlio

REPO = Path(__file__).resolve().parents[1]
SHIPPED = sorted(p for d in ("config", "launch") for p in (REPO / d).rglob("*.yaml"))


def test_the_package_ships_yaml_files() -> None:
    assert len(SHIPPED) >= 10


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: str(p.relative_to(REPO)))
def test_same_values_as_the_pure_python_loader(path: Path) -> None:
    text = path.read_text(encoding="utf-8")
    assert yamlio.safe_load(text) == yaml.safe_load(text)


@pytest.mark.parametrize("text", ["a: [1, 2", "a: !!python/object:os.system x", "\tb: 1"])
def test_refuses_what_the_safe_loader_refuses(text: str) -> None:
    with pytest.raises(yaml.YAMLError):
        yaml.safe_load(text)
    with pytest.raises(yaml.YAMLError):
        yamlio.safe_load(text)
