"""Every field of `raps train`'s config has a declared domain (`raps.agents.domains`), and a value outside
it is refused by validation, naming the field, the value and what is allowed, before any env is built:
by `train`, `raps train` and `raps sweep --dry-run`."""

from __future__ import annotations

import dataclasses
import importlib
import math
import typing

import pytest
from tiny_run import TASK, tiny

import raps
from raps.agents import domains
from raps.agents.domains import DOMAINS, Choice, Flag, Integer, Real, Rule, config_values, undeclared
from raps.cli import main
from raps.train import TrainConfig, train, validate

#: Bad values of the fields whose domain is a `Rule` (said in words, so not generated below).
RULE_BAD = {
    "task": [5, "", None],
    "robot": [5, ""],
    "controller": [5, ""],
    "run_dir": [5, ""],
    "prior": [5, ""],
    "sac.demo_plans": [5, ""],
    "eval_at": [(), (0,), (5, 5), (10, 5), (2.5,), ("5",), (True,), 5],
    "primitive_set": [5, (1, 2)],
    "sac.net_arch": [(), (0, 32), (-5,), (2.5,), "256", None],
    "ppo.net_arch": [(), (0,), (True,)],
    "sac.ent_coef": ["bogus", "-0.1", "0", "auto_-1", "auto_nan", "inf", "auto_", 0.1, None],
}


def bad_values(name: str, domain) -> list:
    """Values outside `domain` of each kind that applies: below / above its bounds, zero where it is not
    allowed, the wrong type, NaN and inf, None where it is not optional, an unknown string."""
    if isinstance(domain, Integer):
        out = ["5", 2.5, True, math.nan]
        out += [] if domain.low is None else [domain.low - 1, -5 if domain.low > -5 else domain.low - 10]
        out += [] if domain.high is None else [domain.high + 1]
        out += [] if domain.low is None or domain.low <= 0 else [0]
        return _unique(out + ([] if domain.optional else [None]))
    if isinstance(domain, Real):
        out = ["0.5", True, math.nan, math.inf, -math.inf]
        if domain.low > -math.inf:
            out += [domain.low if domain.open_low else domain.low - 0.1, domain.low - 1.0]
        if domain.high < math.inf:
            out += [domain.high if domain.open_high else domain.high + 0.1, domain.high + 1.0]
        return _unique(out + ([] if domain.optional else [None]))
    if isinstance(domain, Choice):
        return ["nosuch", 1, None, True]
    if isinstance(domain, Flag):
        return ["yes", 1, None]
    assert isinstance(domain, Rule)
    assert name in RULE_BAD, f"give bad values for {name} (domain {domain.allowed!r}) in RULE_BAD"
    return RULE_BAD[name]


def _unique(values: list) -> list:
    return list({repr(v): v for v in values}.values())


def with_value(cfg: TrainConfig, name: str, value) -> TrainConfig:
    head, _, rest = name.partition(".")
    if rest:
        return dataclasses.replace(cfg, **{head: dataclasses.replace(getattr(cfg, head), **{rest: value})})
    return dataclasses.replace(cfg, **{name: value})


CASES = [(name, value) for name, domain in DOMAINS.items() for value in bad_values(name, domain)]


def test_every_field_has_a_domain():
    missing = undeclared(TrainConfig())
    assert not missing, (
        f"config field(s) {missing} have no domain: declare what each may be in raps/agents/domains.py "
        "(TRAIN, SAC, PPO or DREAMER), so that validation refuses a bad value before a run starts"
    )
    stale = sorted(set(DOMAINS) - {name for name, _ in config_values(TrainConfig())})
    assert not stale, f"raps/agents/domains.py declares domains of fields that do not exist: {stale}"


def test_defaults_and_the_tiny_configs_are_inside_their_domains():
    domains.check_domains(TrainConfig())
    for algo in ("sac", "ppo", "dreamer"):
        validate(tiny(None, algo, "primitives"))


def test_choices_match_the_annotations():
    """A Literal field's Choice offers exactly the annotation's values (tyro's and the sweep's)."""
    from raps.sweep.fields import train_fields

    for name, spec in train_fields().items():
        if typing.get_origin(spec.annotation) is typing.Literal:
            assert isinstance(DOMAINS[name], Choice), name
            assert set(DOMAINS[name].values) == set(typing.get_args(spec.annotation)), name


@pytest.fixture
def no_env(monkeypatch):
    """Building an env (or anything after validation) fails the test."""

    def refuse(*args, **kwargs):
        raise AssertionError("an env was built: validation let a bad value through")

    # Imported before anything is patched: a module first imported below would bind the patched
    # make_env by its `from raps.agents.common import make_env` and keep it after the test.
    for module in ("raps.agents.dreamer.trainer", "raps.agents.sb3.trainer", "raps.train"):
        importlib.import_module(module)

    monkeypatch.setattr(raps, "make", refuse)
    monkeypatch.setattr("raps.agents.common.make_env", refuse)
    monkeypatch.setattr("raps.train.make_env", refuse)
    monkeypatch.setattr("raps.agents.sb3.trainer.make_env", refuse)
    monkeypatch.setattr("raps.agents.dreamer.trainer.make_env", refuse)


def test_every_field_has_bad_values_of_its_kind():
    assert {name for name, _ in CASES} == set(DOMAINS)


@pytest.mark.parametrize("name,value", CASES, ids=[f"{n}={v!r}" for n, v in CASES])
def test_a_value_outside_its_domain_is_refused_before_anything_runs(tmp_path, no_env, name, value):
    run = tmp_path / "run"
    with pytest.raises(ValueError) as error:
        train(with_value(tiny(run, "sac", "primitives"), name, value))
    message = str(error.value)
    assert message.startswith(f"{name} must be ") or message.startswith(f"{name}={value!r} is not allowed")
    assert repr(value) in message
    assert f"{name} must be {DOMAINS[name].allowed}" in message or "choose one of" in message
    assert not run.exists()


@pytest.mark.parametrize(
    "flags,expected",
    [
        (["--sac.batch-size", "-5"], "sac.batch_size must be a positive integer, got -5"),
        (["--sac.batch-size", "0"], "sac.batch_size must be a positive integer, got 0"),
        (["--sac.learning-rate", "-0.1"], "sac.learning_rate must be a positive finite number, got -0.1"),
        (["--sac.learning-rate", "nan"], "sac.learning_rate must be a positive finite number, got nan"),
        (["--sac.ent-coef", "bogus"], "sac.ent_coef must be 'auto', 'auto_<initial value>' or a fixed"),
        (["--max-minutes", "-1"], "max_minutes must be a positive number of minutes or None, got -1.0"),
        (["--dreamer.prefill", "-3"], "dreamer.prefill must be a non-negative integer, got -3"),
        (["--ppo.gae-lambda", "1.5"], "ppo.gae_lambda must be a number in [0, 1], got 1.5"),
        (["--seed", "-1"], "seed must be an integer from 0 to 2147483647, got -1"),
    ],
)
def test_raps_train_refuses_values_outside_their_domain(tmp_path, no_env, capsys, flags, expected):
    run = tmp_path / "run"
    assert main(["train", "--task", TASK, "--run-dir", str(run), *flags]) == 2
    assert expected in capsys.readouterr().err
    assert not run.exists()


@pytest.mark.parametrize(
    "field,value,expected",
    [
        ("sac.batch_size", -5, "sac.batch_size must be a positive integer, got -5"),
        ("sac.batch_size", 0, "sac.batch_size must be a positive integer, got 0"),
        ("sac.learning_rate", -0.1, "sac.learning_rate must be a positive finite number, got -0.1"),
        ("sac.ent_coef", "bogus", "sac.ent_coef must be 'auto'"),
        ("max_minutes", -1, "max_minutes must be a positive number of minutes or None, got -1.0"),
    ],
)
def test_sweep_dry_run_refuses_values_outside_their_domain(tmp_path, no_env, capsys, field, value, expected):
    yaml = pytest.importorskip("yaml")
    data = {
        "name": "bad",
        "base": {"algo": "sac", "total_steps": 20, field: value},
        "grid": {"seed": [0, 1]},
        "scales": {"cpu": {}},
    }
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(data))
    argv = ["sweep", str(path), "--dry-run", "--storage", str(tmp_path / "sweeps")]
    assert main(argv) == 2
    assert expected in capsys.readouterr().err


def test_ppo_minibatches_and_dreamer_pixels_are_checked_before_anything_runs(tmp_path, no_env):
    base = tiny(tmp_path / "run", "ppo", "primitives")
    with pytest.raises(ValueError, match=r"ppo.n_minibatches=3 must divide a rollout.* = 20"):
        train(dataclasses.replace(base, ppo=dataclasses.replace(base.ppo, n_minibatches=3)))
    dreamer = dataclasses.replace(tiny(tmp_path / "run", "dreamer", "primitives"), obs="pixels")
    with pytest.raises(ValueError, match="Dreamer's pixel encoder and decoder are 64x64"):
        train(dataclasses.replace(dreamer, image_size=84))
    with pytest.raises(ValueError, match="robot= applies to"):
        train(dataclasses.replace(base, robot="UR5e"))
    assert not (tmp_path / "run").exists()


def test_an_unknown_field_suggests_the_closest_names():
    from raps.sweep import fields

    with pytest.raises(ValueError) as error:
        fields.check_value("sac.batch_sise", 16)
    message = str(error.value)
    assert message.startswith("unknown field 'sac.batch_sise'; did you mean")
    assert "'sac.batch_size'" in message and "dreamer.model_lr" not in message
    with pytest.raises(ValueError, match=r"'learning_rate'.*'sac.learning_rate'.*'ppo.learning_rate'"):
        fields.check_value("learning_rate", 1e-3)
    with pytest.raises(ValueError, match="no field has a similar name; raps train --help lists them"):
        fields.check_value("zzzz", 1)
