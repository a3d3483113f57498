"""Dotted --set / --sweep keys: parsing to the leaf's dtype, broadcasting, errors."""

import numpy as np
import pytest
from flax import struct

from jaxevo.runner import params as P


@struct.dataclass
class Env:
    shade: np.ndarray
    steps: np.ndarray
    lit: np.ndarray


@struct.dataclass
class TaskParams:
    env: Env
    alpha: float
    weights: dict


def _task_params():
    return P.normalize(
        TaskParams(
            env=Env(
                shade=np.ones(3, np.float32), steps=np.int32(10), lit=np.bool_(True)
            ),
            alpha=1.0,
            weights={"a": np.float32(0.5)},
        )
    )


@struct.dataclass
class StratParams:
    sigma: float = 0.1


def test_normalize_makes_float32_int32_bool_arrays():
    tp = _task_params()
    assert tp.alpha.dtype == np.float32 and tp.alpha.shape == ()
    assert tp.env.steps.dtype == np.int32 and tp.env.lit.dtype == bool


def test_valid_keys_show_env_shortcut():
    keys = P.valid_keys(_task_params(), P.normalize(StratParams()))
    assert keys == [
        "env.shade",
        "env.steps",
        "env.lit",
        "task.alpha",
        "task.weights.a",
        "strategy.sigma",
    ]


def test_apply_parses_and_broadcasts():
    tp, sp = P.apply(
        _task_params(),
        P.normalize(StratParams()),
        {
            "env.shade": "0.1",
            "task.env.steps": "25",
            "env.lit": "false",
            "task.weights.a": 2,
            "strategy.sigma": "0.3",
        },
    )
    np.testing.assert_array_equal(tp.env.shade, np.full(3, 0.1, np.float32))
    assert tp.env.shade.dtype == np.float32
    assert int(tp.env.steps) == 25 and tp.env.steps.dtype == np.int32
    assert not bool(tp.env.lit)
    assert float(tp.weights["a"]) == 2.0
    assert float(sp.sigma) == np.float32(0.3)
    full = P.apply(_task_params(), StratParams(), {"env.shade": [0.1, 0.2, 0.3]})[0]
    np.testing.assert_allclose(full.env.shade, [0.1, 0.2, 0.3])


@pytest.mark.parametrize(
    "key, value, message",
    [
        ("task.nope", "1", "unknown key 'task.nope'; valid keys: env.shade"),
        ("strategy.pop_size", "8", "static"),
        ("strategy.antithetic", "1", "not a tunable parameter"),
        ("alpha", "1", "must start with one of task., env., strategy."),
        ("pop", "8", "static"),
        ("generations.x", "8", "static"),
        ("world.alpha", "1", "unknown scope 'world'; valid: task, env, strategy"),
        ("task.alpha", "abc", "task.alpha expects a float, got 'abc'"),
        ("task.alpha", "nan", "must be a finite number"),
        ("task.alpha", True, "expects a float"),
        ("env.steps", "2.5", "env.steps expects an int, got '2.5'"),
        ("env.steps", "99999999999", r"must be in \[-2147483648, 2147483647\]"),
        ("env.steps", 1.5, "expects an int"),
        ("env.lit", "maybe", r"expects a bool \(true/false\)"),
        ("env.shade", [1.0, 2.0], r"has shape \(3,\); got a value of shape \(2,\)"),
    ],
)
def test_apply_errors_are_one_clear_line(key, value, message):
    with pytest.raises(ValueError, match=message) as info:
        P.apply(_task_params(), P.normalize(StratParams()), {key: value})
    assert "\n" not in str(info.value)


def test_parse_assignment_and_sweep():
    assert P.parse_assignment(" task.a = 1 ") == ("task.a", "1")
    assert P.parse_sweep("task.a=1,2, 3") == ("task.a", ["1", "2", "3"])
    for bad in ("task.a", "=1", "task.a="):
        with pytest.raises(ValueError, match="expected key=value"):
            P.parse_assignment(bad)
    with pytest.raises(ValueError, match="empty value"):
        P.parse_sweep("task.a=1,,2")
    with pytest.raises(ValueError, match="repeats a value"):
        P.parse_sweep("task.a=1,1")


def test_sweep_points_are_the_product_first_key_slowest():
    points = P.sweep_points({"a": [1, 2], "b": ["x", "y", "z"]})
    assert len(points) == 6
    assert points[0] == {"a": 1, "b": "x"} and points[3] == {"a": 2, "b": "x"}
    assert P.sweep_points({}) == [{}]


def test_stack_adds_leading_axis():
    a = _task_params()
    b = P.apply(a, StratParams(), {"task.alpha": 3})[0]
    stacked = P.stack([a, b])
    np.testing.assert_array_equal(stacked.alpha, [1.0, 3.0])
    assert stacked.env.shade.shape == (2, 3)
