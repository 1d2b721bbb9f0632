"""The typed YAML config system: what a user's typo in a config file turns into."""

from __future__ import annotations

import dataclasses
from typing import Literal

import pytest

from avsn.config import ConfigError, from_dict, load_yaml, override, to_dict


@dataclasses.dataclass(frozen=True)
class Inner:
    rate_hz: float = 10.0
    mode: Literal["realtime", "lockstep"] = "realtime"


@dataclasses.dataclass(frozen=True)
class Outer:
    name: str
    inner: Inner = dataclasses.field(default_factory=Inner)
    sizes: tuple[int, ...] = (1, 2)
    pair: tuple[float, float] = (0.0, 1.0)
    extra: dict[str, int] = dataclasses.field(default_factory=dict)
    maybe: int | None = None

    def __post_init__(self):
        if not self.name:
            raise ValueError("name must not be empty")


def test_round_trip_and_int_to_float():
    cfg = from_dict(Outer, {"name": "a", "inner": {"rate_hz": 20}, "sizes": [3], "maybe": 4})
    assert cfg.inner.rate_hz == 20.0 and isinstance(cfg.inner.rate_hz, float)
    assert cfg.sizes == (3,)
    assert from_dict(Outer, to_dict(cfg)) == cfg


@pytest.mark.parametrize(
    "data, path",
    [
        ({"name": "a", "inner": {"rate_hz": "fast"}}, "inner.rate_hz"),
        ({"name": "a", "inner": {"mode": "async"}}, "inner.mode"),
        ({"name": "a", "inner": {"rte_hz": 1}}, "inner.rte_hz"),
        ({"name": "a", "pair": [1.0]}, "pair"),
        ({"name": "a", "sizes": [1, True]}, "sizes[1]"),
        ({"name": "a", "extra": {"k": 1.5}}, "extra.k"),
        ({}, "name"),
    ],
)
def test_errors_name_the_key(data, path):
    with pytest.raises(ConfigError) as e:
        from_dict(Outer, data)
    assert e.value.path == path
    assert path in str(e.value)


def test_exponent_without_dot_is_a_float_not_a_string():
    # PyYAML reads 1e-4 as the string "1e-4"; a float field must still take it
    cfg = override(from_dict(Outer, {"name": "a"}), ["inner.rate_hz=1e-4"])
    assert cfg.inner.rate_hz == 1e-4
    with pytest.raises(ConfigError, match="expected a number"):
        from_dict(Outer, {"name": "a", "inner": {"rate_hz": "1e-4x"}})


def test_post_init_validation_becomes_config_error():
    with pytest.raises(ConfigError, match="name must not be empty"):
        from_dict(Outer, {"name": ""})


def test_load_yaml_reports_file_and_malformed(tmp_path):
    good = tmp_path / "good.yaml"
    good.write_text("name: x\ninner:\n  mode: lockstep\n")
    assert load_yaml(Outer, good).inner.mode == "lockstep"
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: [unclosed\n")
    with pytest.raises(ConfigError, match="malformed YAML") as e:
        load_yaml(Outer, bad)
    assert str(bad) in str(e.value)
    with pytest.raises(ConfigError, match="cannot read"):
        load_yaml(Outer, tmp_path / "missing.yaml")


def test_override_parses_yaml_values_and_rejects_unknown_keys():
    cfg = from_dict(Outer, {"name": "a"})
    cfg2 = override(cfg, ["inner.rate_hz=5", "sizes=[4, 5]"])
    assert cfg2.inner.rate_hz == 5.0 and cfg2.sizes == (4, 5)
    with pytest.raises(ConfigError, match="no such key"):
        override(cfg, ["inner.nope=1"])


@dataclasses.dataclass(frozen=True)
class Named:
    name: str
    rate_hz: float = 1.0
    params: dict[str, str] = dataclasses.field(default_factory=dict)


@dataclasses.dataclass(frozen=True)
class Run:
    roles: list[Named] = dataclasses.field(default_factory=list)
    sizes: tuple[int, ...] = (1, 2)


def test_override_steps_through_lists_by_index_or_by_name():
    run = from_dict(Run, {"roles": [{"name": "sim"}, {"name": "rl", "params": {"policy": "a"}}]})
    out = override(run, ["roles.rl.params.policy=nav2", "roles.0.rate_hz=5", "sizes.1=7"])
    assert out.roles[1].params == {"policy": "nav2"} and out.roles[0].rate_hz == 5.0 and out.sizes == (1, 7)
    assert run.roles[1].params == {"policy": "a"}  # the original is untouched
    with pytest.raises(ConfigError, match="no element 'fusion'"):
        override(run, ["roles.fusion.rate_hz=1"])
    with pytest.raises(ConfigError, match="no element '5'"):
        override(run, ["roles.5.rate_hz=1"])
