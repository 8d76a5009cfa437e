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


# --- one declarative mechanism: every config a Config, its checks declared on its fields ---------------------


def _registered_configs():
    from uvfa.experiments import registry
    from uvfa.learn import pacman_config
    from uvfa.learn.neural_horde import NeuralHordeConfig

    out = [("params", s, c) for s, c in SECTIONS.items()]
    out += [("experiments", s, c) for s, c in registry.SECTIONS.items()]
    out += [("pacman", s, c) for s, c in pacman_config.SECTIONS.items()]
    return out + [("neural_horde", "horde", NeuralHordeConfig)]


REGISTERED = _registered_configs()


@pytest.mark.parametrize("where, section, cls", REGISTERED, ids=[f"{w}:{s}" for w, s, _ in REGISTERED])
def test_every_registered_config_is_a_declared_config(where, section, cls):
    from uvfa.core.validate import Config

    assert issubclass(cls, Config) and dataclasses.is_dataclass(cls) and cls.__dataclass_params__.frozen
    assert cls.section == section
    own = [k.__qualname__ for k in cls.__mro__ if k is not Config and "validate" in vars(k)]
    assert own == [], f"{cls.__qualname__} writes its own validate(); declare the checks on the fields"
    for f in dataclasses.fields(cls):  # a declared check is a callable with its extra arguments
        if "check" in f.metadata:
            check, args, kwargs = f.metadata["check"]
            assert callable(check) and isinstance(args, tuple) and isinstance(kwargs, dict), f.name
    cls()  # the defaults pass every check


def test_check_together_only_where_fields_are_tied():
    from uvfa.core.validate import Config

    tied = sorted(
        {f"{c.__module__}.{c.__qualname__}" for _, _, c in REGISTERED if c.check_together is not Config.check_together}
    )
    assert tied == [
        # layout_file is needed exactly when the env is a layout file (file, lava_file)
        # an arch or model sharing phi's layers with psi needs goals that are states (not a gym world's)
        "uvfa.experiments.bootstrapping.Fig11Config",
        "uvfa.experiments.completion.Fig13Config",
        "uvfa.experiments.completion.Fig5Config",
        "uvfa.experiments.completion.Fig6Config",
        "uvfa.experiments.curves.Fig3Config",
        "uvfa.experiments.curves.LavaFig3Config",
        "uvfa.experiments.extrapolation.Fig8Config",
        "uvfa.experiments.factors.Fig4Config",
        "uvfa.experiments.horde.Fig9Config",  # rank <= n_demons, b3_max vs b3_min, goals vs the layout's states
        "uvfa.experiments.interpolation.Fig7Config",
        "uvfa.experiments.interpolation.LavaFig7Config",
        "uvfa.experiments.transfer.Fig12BootstrapConfig",
        "uvfa.experiments.transfer.Fig12Config",
        "uvfa.learn.pacman_config.HordeConfig",  # the training settings, as NeuralHordeConfig checks them
        "uvfa.learn.pacman_config.PelletsConfig",  # train + test <= 150
    ]


def test_direct_construction_validates_with_the_params_messages():
    from uvfa.experiments.registry import SECTIONS as S  # section -> config class
    from uvfa.learn.neural_horde import NeuralHordeConfig

    cases = [
        (
            lambda: S["fig8_extrapolation"](seeds=(0, -1)),
            "fig8_extrapolation.seeds: must be a list of integers >= 0, got [0, -1]",
        ),
        (lambda: S["fig8_extrapolation"](test_room=-1), "fig8_extrapolation.test_room: must be >= 0, got -1"),
        (
            lambda: S["fig3_learning_curves"](methods=("sgd",)),
            "fig3_learning_curves.methods: each must be one of e2e_concat, e2e_dot, two_stage_dot, got 'sgd'",
        ),
        (lambda: S["fig5_rank"](sparsity=1.0), "fig5_rank.sparsity: must lie in [0, 1), got 1.0"),
        (
            lambda: S["fig2_embeddings"](tsne_iterations=10),
            "fig2_embeddings.tsne_iterations: must be >= 250 (sklearn's minimum), got 10",
        ),
        (
            lambda: S["fig9_horde"](rank=13),
            "fig9_horde.rank: rank 13 exceeds the 12 columns (n_demons) of the data matrix; lower it",
        ),
        (lambda: S["fig9_horde"](b3_max=250), "fig9_horde.b3_max: must be a multiple of b3_min = 100, got 250"),
        (
            lambda: S["lava_fig7_interpolation"](samples=(100, 0)),
            "lava_fig7_interpolation.samples: must be a list of integers >= 1, got [100, 0]",
        ),
        (lambda: S["fig13_completion"](env="four_room"), "fig13_completion.env: must be one of "),
        (
            lambda: S["fig11_bootstrap"](held_out_fractions=()),
            "fig11_bootstrap.held_out_fractions: must list at least one fraction",
        ),
        (lambda: S["fig12_bootstrap"](seeds=()), "fig12_bootstrap.seeds: must list at least one seed"),
        (lambda: S["figD_embeddings"](runs=()), "figD_embeddings.runs: must list at least one env/model run"),
        (lambda: S["figD_embeddings"](runs=("mars/q",)), "figD_embeddings.runs: each run must be 'env/model'"),
        (lambda: NeuralHordeConfig(lr=0.0), "horde.lr: must be a finite number > 0, got 0.0"),
        (
            lambda: NeuralHordeConfig(grad_clip=-1.0),
            "horde.grad_clip: must be a finite number >= 0 (0 = no clipping), got -1.0",
        ),
        (
            lambda: NeuralHordeConfig(target_update_every=-1),
            "horde.target_update_every: must be an integer >= 0 (0 = no target network), got -1",
        ),
        (lambda: NeuralHordeConfig(updates=1.5), "horde.updates: must be an integer >= 1, got 1.5"),
    ]
    for build, message in cases:
        with pytest.raises(ConfigError) as info:
            build()
        assert str(info.value).startswith(message), str(info.value)


def test_list_and_bound_validators():
    import numpy as np

    from uvfa.core.validate import check_at_least, check_finite, check_int_list, check_nonempty, check_number

    check_nonempty("s.k", (0.5,), "fraction", check_number, 0.0, 1.0, low_open=False)
    with pytest.raises(ConfigError, match=r"^s\.k: must list at least one fraction$"):
        check_nonempty("s.k", (), "fraction")
    with pytest.raises(ConfigError, match=r"^s\.k: must be a number in \[0.0, 1.0\), got 1.0$"):
        check_nonempty("s.k", (0.0, 1.0), "fraction", check_number, 0.0, 1.0, low_open=False)
    check_int_list("s.k", (1, 2.0, np.int64(3)))
    check_int_list("s.k", (0,), 0)
    for bad in [(1, 0), (1.5,), ("1",), (float("nan"),), (True,)]:
        with pytest.raises(ConfigError, match=r"^s\.k: must be a list of integers >= 1, got "):
            check_int_list("s.k", bad)
    check_at_least("s.k", 250, 250)
    with pytest.raises(ConfigError, match=r"^s\.k: must be >= 250 \(why\), got 249$"):
        check_at_least("s.k", 249, 250, why="why")
    check_finite("s.k", np.float32(0.1))
    check_finite("s.k", 0, inclusive=True)
    for bad in [0, -1.0, float("inf"), float("nan"), True, "1"]:
        with pytest.raises(ConfigError, match=r"^s\.k: must be a finite number > 0, got "):
            check_finite("s.k", bad)


def test_a_config_error_keeps_its_param_and_is_renamed_by_it():
    err = ConfigError.of("env.gamma", "must lie in (0, 1), got 2")
    assert str(err) == "env.gamma: must lie in (0, 1), got 2" and err.param == "env.gamma"
    renamed = err.renamed({"env.gamma": "fig9_horde.gamma"})
    assert str(renamed) == "fig9_horde.gamma: must lie in (0, 1), got 2" and renamed.param == "fig9_horde.gamma"
    assert err.renamed({"env.name": "x.env"}) is err  # another param: unchanged
    plain = ConfigError("env.gamma: text alone")  # built from its message: no param to rename by
    assert plain.param is None and plain.renamed({"env.gamma": "x.gamma"}) is plain


@pytest.mark.parametrize(
    "env, layout_file, gamma, expected",
    [
        ("nowhere", "", 0.9, r"^fig7_interpolation\.env: unknown environment 'nowhere'"),
        ("four_rooms", "", 1.5, r"^fig7_interpolation\.gamma: must lie in \(0, 1\), got 1.5$"),
        ("file", "no_such.txt", 0.9, r"^fig7_interpolation\.layout_file: no such layout file: no_such.txt$"),
        ("lava_file", "no_such.txt", 0.9, r"^fig7_interpolation\.layout_file: no such layout file: no_such.txt$"),
    ],
)
def test_experiment_world_names_the_sections_params(env, layout_file, gamma, expected):
    from uvfa.experiments.common import experiment_world

    with pytest.raises(ConfigError, match=expected):
        experiment_world("fig7_interpolation", env, layout_file, gamma)
