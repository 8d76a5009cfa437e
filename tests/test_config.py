"""Typed configs: defaults, unknown keys and bad values, each a ConfigError naming the param."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from uvfa.core.config import (
    SECTIONS,
    EnvConfig,
    EvaluateConfig,
    FactoriseConfig,
    GenerateConfig,
    HordeConfig,
    RegressConfig,
    from_mapping,
)
from uvfa.core.errors import ConfigError


@pytest.mark.parametrize("section", sorted(SECTIONS))
@pytest.mark.parametrize("values", [None, {}])
def test_defaults_accepted(section, values):
    cls = SECTIONS[section]
    assert from_mapping(cls, section, values) == cls()


def test_defaults_match_paper():
    assert RegressConfig().lr == 0.005 and RegressConfig().batch_size == 20 and RegressConfig().hidden == 128
    assert EvaluateConfig().tau == 0.05
    assert FactoriseConfig().rank == 7


def test_params_yaml_accepted():
    yaml = pytest.importorskip("yaml")
    path = Path(__file__).resolve().parents[1] / "params.yaml"
    if not path.is_file():
        pytest.skip("params.yaml not present")
    params = yaml.safe_load(path.read_text())
    for section, cls in SECTIONS.items():
        config = from_mapping(cls, section, params.get(section))
        assert isinstance(config, cls)


def test_values_set_and_coerced():
    c = from_mapping(EnvConfig, "env", {"name": "file", "layout_file": "x.txt", "gamma": 0.5})
    assert c == EnvConfig(name="file", layout_file="x.txt", gamma=0.5)
    # an integer for a float is accepted and stored as float
    h = from_mapping(HordeConfig, "horde", {"lr": 1})
    assert h.lr == 1.0 and isinstance(h.lr, float)
    assert from_mapping(GenerateConfig, "generate", {"steps": 1, "seed": 0}).steps == 1
    r = from_mapping(
        RegressConfig, "regress", {"device": "cuda", "state_features": "coords", "goal_features": "onehot"}
    )
    assert (r.device, r.state_features, r.goal_features) == ("cuda", "coords", "onehot")


def test_configs_frozen():
    with pytest.raises(dataclasses.FrozenInstanceError):
        EnvConfig().gamma = 0.5


@pytest.mark.parametrize(
    "section, key",
    [("env", "gama"), ("generate", "episodes"), ("horde", "lr_decay"), ("regress", "Steps"), ("evaluate", "rank")],
)
def test_unknown_key(section, key):
    with pytest.raises(ConfigError, match=rf"^{section}\.{key}: unknown key") as info:
        from_mapping(SECTIONS[section], section, {key: 1})
    # the message lists what is allowed
    for f in dataclasses.fields(SECTIONS[section]):
        assert f.name in str(info.value)


def test_not_a_mapping():
    with pytest.raises(ConfigError, match="^horde: expected a mapping"):
        from_mapping(HordeConfig, "horde", [1, 2])
    with pytest.raises(ConfigError, match="^env: expected a mapping"):
        from_mapping(EnvConfig, "env", "four_rooms")


BAD_VALUES = [
    # non-positive counts
    ("generate", "steps", 0),
    ("generate", "steps", -5),
    ("generate", "episode_length", 0),
    ("horde", "updates", 0),
    ("regress", "steps", 0),
    ("regress", "batch_size", 0),
    ("regress", "hidden", -1),
    ("regress", "log_every", 0),
    ("evaluate", "figure_goals", 0),
    # seeds
    ("generate", "seed", -1),
    ("horde", "seed", -1),
    ("regress", "seed", -3),
    # fractions and discounts in (0, 1)
    ("horde", "train_goal_fraction", 0.0),
    ("horde", "train_goal_fraction", 1.0),
    ("horde", "train_goal_fraction", -0.2),
    ("horde", "train_goal_fraction", 1.5),
    ("horde", "train_goal_fraction", float("nan")),
    ("env", "gamma", 0.0),
    ("env", "gamma", 1.0),
    ("env", "gamma", 1),
    ("env", "gamma", -0.1),
    ("env", "gamma", float("nan")),
    # step sizes
    ("horde", "lr", 0.0),
    ("horde", "lr", 1.01),
    ("horde", "lr", float("nan")),
    ("regress", "lr", 0.0),
    ("regress", "lr", -0.001),
    ("regress", "lr", float("inf")),
    ("regress", "lr", float("nan")),
    # temperature
    ("evaluate", "tau", 0.0),
    ("evaluate", "tau", -1.0),
    ("evaluate", "tau", float("inf")),
    ("evaluate", "tau", float("nan")),
    # rank
    ("factorise", "rank", 0),
    ("factorise", "rank", -2),
    # choices
    ("regress", "device", "gpu"),
    ("regress", "device", "CUDA"),
    ("evaluate", "device", "tpu"),
    ("regress", "state_features", "pixels"),
    ("regress", "goal_features", ""),
    # wrong types
    ("generate", "steps", "100"),
    ("generate", "steps", 100.0),
    ("generate", "steps", True),
    ("generate", "seed", False),
    ("factorise", "rank", 7.5),
    ("factorise", "rank", True),
    ("factorise", "rank", None),
    ("regress", "batch_size", [20]),
    ("env", "gamma", "0.9"),
    ("env", "gamma", True),
    ("env", "gamma", None),
    ("evaluate", "tau", "0.05"),
    ("horde", "lr", False),
    ("env", "name", 3),
    ("env", "layout_file", None),
    ("regress", "device", 0),
    ("regress", "state_features", ["onehot"]),
]


@pytest.mark.parametrize("section, key, value", BAD_VALUES, ids=[f"{s}.{k}={v!r}" for s, k, v in BAD_VALUES])
def test_bad_value(section, key, value):
    with pytest.raises(ConfigError) as info:
        from_mapping(SECTIONS[section], section, {key: value})
    assert str(info.value).startswith(f"{section}.{key}: ")


GOOD_EDGE_VALUES = [
    ("horde", "lr", 1.0),
    ("horde", "train_goal_fraction", 1e-9),
    ("env", "gamma", 0.999999),
    ("generate", "seed", 0),
    ("factorise", "rank", 1),
    ("evaluate", "tau", 1e-6),
    ("regress", "lr", 10),
]


@pytest.mark.parametrize("section, key, value", GOOD_EDGE_VALUES)
def test_good_edge_values(section, key, value):
    config = from_mapping(SECTIONS[section], section, {key: value})
    assert getattr(config, key) == value


def test_first_bad_value_is_reported_with_its_param():
    with pytest.raises(ConfigError, match="^regress.batch_size"):
        from_mapping(RegressConfig, "regress", {"steps": 10, "batch_size": "20"})
