"""Task contract and registry: registration, lookup, task files, the toy tasks against
an independent float64 NumPy reference."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxevo import tasks
from jaxevo.tasks import EvalResult, Task
from jaxevo_tasks.toy import TOY_BITS, TOY_REACH


def test_builtin_toy_tasks_are_registered():
    names = tasks.names()
    assert {"toy-reach", "toy-bits"} <= set(names)
    assert names == sorted(names)
    assert tasks.get("toy-reach") is TOY_REACH
    assert [t.name for t in tasks.tasks()] == names


def test_get_unknown_lists_valid_names():
    with pytest.raises(
        ValueError,
        match="unknown task 'nope'.*toy-bits, toy-pursuit, toy-qd, toy-reach",
    ):
        tasks.get("nope")


def test_register_rejects_duplicates_and_bad_metadata():
    with pytest.raises(ValueError, match="already registered"):
        tasks.register(TOY_REACH)
    bad_kind = dataclasses.replace(TOY_BITS)
    object.__setattr__(bad_kind, "genome_kind", "float")
    with pytest.raises(
        ValueError, match="genome_kind 'float' is invalid; valid: real, bits"
    ):
        tasks.register(bad_kind)
    with pytest.raises(ValueError, match="not a jaxevo Task"):
        tasks.register(object())


TASK_FILE = """
import dataclasses
import jax.numpy as jnp
from jaxevo.tasks import EvalResult, Task, register

@dataclasses.dataclass(frozen=True)
class Line(Task):
    name = "file-line"
    description = "fitness = -|x - 1|^2"
    n: int = 3

    @property
    def genome_size(self):
        return self.n

    def default_params(self):
        return {"target": jnp.float32(1.0)}

    def evaluate(self, key, genome, params):
        f = -jnp.sum((genome - params["target"]) ** 2)
        return EvalResult(f, {"dist": f}, jnp.float32(self.n))

TASK = register(Line())
"""


def test_load_task_file_does_not_register(tmp_path):
    path = tmp_path / "my_task.py"
    path.write_text(TASK_FILE)
    task = tasks.load_task_file(path)
    assert task.name == "file-line" and task.genome_size == 3
    assert "file-line" not in tasks.names()
    assert tasks.resolve(str(path)).name == "file-line"
    out = task.evaluate(jax.random.key(0), jnp.ones(3), task.default_params())
    assert float(out.fitness) == 0.0


@pytest.mark.parametrize(
    "text, message",
    [
        ("x = 1\n", "must define TASK"),
        ("raise RuntimeError('boom')\n", "failed to import: RuntimeError: boom"),
        ("def broken(:\n", "failed to import: SyntaxError"),
    ],
)
def test_load_task_file_errors(tmp_path, text, message):
    path = tmp_path / "bad.py"
    path.write_text(text)
    with pytest.raises(ValueError, match=message):
        tasks.load_task_file(path)


def test_load_task_file_missing(tmp_path):
    with pytest.raises(ValueError, match="does not exist"):
        tasks.load_task_file(tmp_path / "missing.py")


def test_quick_task_and_runner_defaults():
    quick = TOY_REACH.quick_task()
    assert quick is TOY_REACH  # toy-reach's quick keys are all runner defaults
    assert TOY_REACH.runner_defaults(quick=True) == {
        "generations": 20,
        "pop_size": 16,
        "seeds": 2,
    }
    bits = dataclasses.replace(TOY_BITS)
    object.__setattr__(bits, "quick", {"n_bits": 8, "generations": 3})
    assert bits.quick_task().n_bits == 8
    assert bits.runner_defaults(quick=True)["generations"] == 3
    assert TOY_REACH.static_fields() == {"n_steps": 20}


def test_base_task_methods_must_be_overridden():
    task = Task()
    with pytest.raises(NotImplementedError):
        task.genome_size  # noqa: B018
    with pytest.raises(NotImplementedError):
        task.evaluate(None, None, None)
    with pytest.raises(NotImplementedError, match="no rollout"):
        task.rollout(None, None, None)


def _reach_reference(genome, start, params, n_steps):
    """float64 NumPy toy-reach: 4-4-2 tanh net, pos += speed * out."""
    g = np.asarray(genome, np.float64)
    w1, b1 = g[:16].reshape(4, 4), g[16:20]
    w2, b2 = g[20:28].reshape(4, 2), g[28:30]
    target = np.asarray(params.env.target, np.float64)
    pos = np.asarray(start, np.float64) * float(params.env.start_range)
    dists, efforts = [], []
    for _ in range(n_steps):
        obs = np.concatenate([pos, target - pos])
        out = np.tanh(np.tanh(obs @ w1 + b1) @ w2 + b2)
        pos = pos + float(params.env.speed) * out
        dists.append(np.linalg.norm(target - pos))
        efforts.append(np.sum(out**2))
    distance = -np.mean(dists)
    effort = -float(params.effort_weight) * np.mean(efforts)
    active = np.sum(np.abs(w1) > params.active_threshold) + np.sum(
        np.abs(w2) > params.active_threshold
    )
    return distance + effort, distance, effort, active


def test_toy_reach_matches_float64_reference():
    params = TOY_REACH.default_params()
    genomes = jax.random.normal(jax.random.key(3), (6, TOY_REACH.genome_size))
    keys = jax.random.split(jax.random.key(4), 6)
    out = jax.jit(jax.vmap(TOY_REACH.evaluate, (0, 0, None)))(keys, genomes, params)
    for i in range(6):
        start = jax.random.uniform(keys[i], (2,), jnp.float32, -1.0, 1.0)
        fit, dist, eff, active = _reach_reference(
            genomes[i], start, params, TOY_REACH.n_steps
        )
        np.testing.assert_allclose(out.fitness[i], fit, rtol=1e-5, atol=1e-6)
        np.testing.assert_allclose(out.terms["distance"][i], dist, rtol=1e-5, atol=1e-6)
        np.testing.assert_allclose(out.terms["effort"][i], eff, rtol=1e-5, atol=1e-7)
        assert float(out.network_size[i]) == active
    again = jax.jit(jax.vmap(TOY_REACH.evaluate, (0, 0, None)))(keys, genomes, params)
    assert np.array_equal(out.fitness, again.fitness)  # same key -> same result
    rollout = TOY_REACH.rollout(keys[0], genomes[0], params)
    assert rollout["pose"].shape == (TOY_REACH.n_steps, 3)
    assert rollout["activations"].shape == (TOY_REACH.n_steps, 6)


def test_toy_bits_is_weighted_onemax():
    params = TOY_BITS.default_params()
    bits = (jax.random.uniform(jax.random.key(0), (32,)) > 0.5).astype(jnp.uint8)
    out = TOY_BITS.evaluate(jax.random.key(1), bits, params)
    assert isinstance(out, EvalResult)
    assert float(out.fitness) == float(np.sum(np.asarray(bits)))
    assert TOY_BITS.rollout(None, bits, params)["cumulative"][-1] == out.fitness
