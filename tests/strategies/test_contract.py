"""The ask/tell contract, for every registered strategy: registry, loop == scan,
determinism, invalid fitness handling, sweeps by vmap, bad input."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxevo.strategies as S
from tests.strategies.helpers import DIM, POP, leaves_np, small, sphere, tell

NAMES = S.names()
GENS = 5


def _loop(strategy, key, fitness_fn=sphere, gens=GENS):
    """Python loop over the jitted ask/tell; returns (state, genomes list, metrics)."""
    k_init, k_run = jax.random.split(key)
    state = strategy.init(k_init, strategy.default_params())
    genomes_seen, metrics_seen = [], []
    for k in jax.random.split(k_run, gens):
        genomes, state = strategy.ask(k, state)
        state, metrics = tell(strategy, state, genomes, fitness_fn(genomes))
        genomes_seen.append(np.asarray(genomes))
        metrics_seen.append(jax.tree_util.tree_map(np.asarray, metrics))
    return state, genomes_seen, metrics_seen


def test_registry_lists_all_families():
    assert {"ga", "ga-paper002", "openes", "snes", "cmaes", "sep-cmaes", "pgpe"} <= set(
        NAMES
    )
    assert NAMES == sorted(S.REGISTRY)
    assert S.make("ga-paper002", genome_size=325).pop_size == 100
    assert S.make("cmaes", genome_size=10).pop_size == 10  # 4 + floor(3 ln 10)


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: S.make("nope", pop_size=4, genome_size=3), "valid: .*cmaes"),
        (lambda: S.make("cmaes", pop_size=4, genome_size=3, sigma=1), "unknown option"),
        (lambda: S.make("cmaes", pop_size=4), "genome_size"),
        (lambda: S.make("cmaes", pop_size=1, genome_size=3), "pop_size must be >= 2"),
        (lambda: S.make("openes", pop_size=5, genome_size=3), "even pop_size"),
        (lambda: S.make("pgpe", pop_size=5, genome_size=3), "even"),
        (
            lambda: S.make("openes", pop_size=4, genome_size=3, optimizer="rmsprop"),
            "adam",
        ),
        (
            lambda: S.make("ga", pop_size=4, genome_size=3, selection="best"),
            "tournament",
        ),
        (lambda: S.make("ga", pop_size=4, genome_size=3, crossover="x"), "two_point"),
        (lambda: S.make("ga", pop_size=4, genome_size=3, genome_kind="int"), "bits"),
        (
            lambda: S.make("ga", pop_size=4, genome_size=3, tournament_size=9),
            "tournament",
        ),
        (lambda: S.make("ga-paper002", genome_size=3, mutation="gaussian"), "bitflip"),
        (lambda: S.make("ga-paper002", genome_size=3, low=0.0), "real genomes only"),
        (
            lambda: S.make("ga", pop_size=4, genome_size=2, crossover="two_point"),
            ">= 3",
        ),
        (lambda: S.make("snes", pop_size=4, genome_size=3, low=1.0, high=0.0), "below"),
        (lambda: S.make("snes", pop_size=4, genome_size=3, low=[0.0, 0.0]), "shape"),
        (lambda: S.make("evosax", pop_size=4, genome_size=3, algorithm="X"), "CMA_ES"),
    ],
)
def test_bad_configuration_raises_one_clear_valueerror(call, match):
    with pytest.raises(ValueError, match=match):
        call()


def test_register_rejects_duplicates_and_non_strategies():
    with pytest.raises(ValueError, match="already registered"):
        S.register("cmaes", S.CMAES)
    with pytest.raises(ValueError, match="Strategy subclass"):
        S.register("not-a-strategy", dict)


def test_out_of_range_params_and_bad_shapes_raise():
    ga = small("ga")
    bad = ga.default_params().replace(mutation_rate=jnp.float32(1.5))
    with pytest.raises(ValueError, match="mutation_rate"):
        ga.init(jax.random.key(0), bad)
    cma = small("cmaes")
    with pytest.raises(ValueError, match="sigma_init"):
        cma.init(jax.random.key(0), cma.default_params().replace(sigma_init=-1.0))
    with pytest.raises(ValueError, match="init_genome"):
        cma.init(jax.random.key(0), init_genome=jnp.zeros(DIM + 1))
    with pytest.raises(ValueError, match="init_population"):
        ga.init(jax.random.key(0), init_population=jnp.zeros((POP, DIM + 1)))
    with pytest.raises(ValueError, match="pass init_genome"):
        cma.init(jax.random.key(0), init_population=jnp.zeros((POP, DIM)))
    state = cma.init(jax.random.key(0))
    genomes, state = cma.ask(jax.random.key(1), state)
    with pytest.raises(ValueError, match="fitness must have shape"):
        cma.tell(state, genomes, jnp.zeros(POP + 1))
    with pytest.raises(ValueError, match="genomes must have shape"):
        cma.tell(state, genomes[:, :-1], jnp.zeros(POP))


def _check_loop_equals_scan_and_contract_fields(strategy):
    """Python loop == lax.scan; shapes, dtypes, metrics keys, best-so-far bookkeeping."""
    key = jax.random.key(3)
    state, genomes_seen, metrics_seen = _loop(strategy, key)

    k_init, k_run = jax.random.split(key)
    state0 = strategy.init(k_init, strategy.default_params())

    def body(state, k):
        genomes, state = strategy.ask(k, state)
        state, metrics = tell(strategy, state, genomes, sphere(genomes))
        return state, (genomes, metrics)

    scan_state, (scan_genomes, scan_metrics) = jax.jit(
        lambda s, ks: jax.lax.scan(body, s, ks)
    )(state0, jax.random.split(k_run, GENS))

    # Integer / bit programs agree bit for bit; float programs within float32 rounding
    # (XLA fuses the scanned program differently from the separately jitted calls).
    for a, b in zip(leaves_np(state), leaves_np(scan_state), strict=True):
        if np.issubdtype(a.dtype, np.floating):
            np.testing.assert_allclose(a, b, rtol=1e-5, atol=1e-6)
        else:
            np.testing.assert_array_equal(a, b)
    np.testing.assert_allclose(
        np.stack(genomes_seen), scan_genomes, rtol=1e-5, atol=1e-6
    )

    assert scan_genomes.shape == (GENS, strategy.pop_size, strategy.genome_size)
    assert scan_genomes.dtype == strategy.dtype
    if strategy.genome_kind == "bits":
        assert set(np.unique(scan_genomes)) <= {0, 1}
    standard = {"best", "mean", "std", "best_so_far", "n_invalid"}
    if strategy.accepts_descriptors or strategy.accepts_objectives:
        assert standard < set(scan_metrics)  # plus the QD / MO metrics
    else:
        assert set(scan_metrics) == standard
    assert int(state.generation) == GENS and state.generation.dtype == jnp.int32
    bests = np.array([m["best"] for m in metrics_seen])
    assert float(state.best_fitness) == pytest.approx(bests.max())
    np.testing.assert_allclose(float(sphere(state.best_genome[None])[0]), bests.max())
    np.testing.assert_array_equal(
        np.array([m["best_so_far"] for m in metrics_seen]), np.maximum.accumulate(bests)
    )


def _check_same_key_same_result_other_key_differs(strategy):
    _, g1, m1 = _loop(strategy, jax.random.key(5))
    _, g2, m2 = _loop(strategy, jax.random.key(5))
    _, g3, _ = _loop(strategy, jax.random.key(6))
    np.testing.assert_array_equal(np.stack(g1), np.stack(g2))
    for a, b in zip(m1, m2, strict=True):
        for k in a:
            np.testing.assert_array_equal(a[k], b[k])
    assert not np.array_equal(np.stack(g1), np.stack(g3))


def _check_invalid_fitness_never_poisons_state_or_metrics(strategy, name):
    """NaN / +-Inf at random (and one all-invalid generation): metrics over valid only,
    best-so-far finite and exact, every float of the state finite."""
    rng = np.random.default_rng(0)
    state = strategy.init(jax.random.key(0))
    best_seen = -np.inf
    for gen, k in enumerate(jax.random.split(jax.random.key(1), 8)):
        genomes, state = strategy.ask(k, state)
        fitness = np.asarray(sphere(genomes), np.float64)
        bad = rng.random(strategy.pop_size) < 0.4
        if gen == 3:
            bad[:] = True  # a whole generation invalid
        fitness[bad] = rng.choice([np.nan, np.inf, -np.inf], size=bad.sum())
        state, metrics = tell(
            strategy, state, genomes, jnp.asarray(fitness, jnp.float32)
        )
        valid = fitness[~bad].astype(np.float32)
        assert int(metrics["n_invalid"]) == bad.sum()
        if valid.size:
            best_seen = max(best_seen, valid.max())
            np.testing.assert_allclose(metrics["best"], valid.max(), rtol=1e-6)
            np.testing.assert_allclose(metrics["mean"], valid.mean(), rtol=1e-5)
            np.testing.assert_allclose(
                metrics["std"], valid.std(), rtol=1e-4, atol=1e-6
            )
        else:
            assert metrics["best"] == -np.inf and metrics["mean"] == -np.inf
            assert metrics["std"] == 0
        assert float(metrics["best_so_far"]) == pytest.approx(best_seen)
        own = state.replace(best_fitness=jnp.zeros(()), params=())
        if name == "evosax":  # evosax's own state starts with best_fitness = +inf
            own = state.inner.mean
        for leaf in leaves_np(own):
            if np.issubdtype(leaf.dtype, np.floating):
                assert np.isfinite(leaf).all()
    assert np.isfinite(np.asarray(state.best_genome, np.float64)).all()
    assert np.isfinite(float(state.best_fitness))


@pytest.mark.parametrize("name", NAMES)
def test_registered_strategy_follows_the_contract(name):
    """One test per strategy so that its jitted ask/tell compile once for all checks."""
    if name == "evosax":
        pytest.importorskip("evosax")
    try:
        strategy = small(name)
    except ValueError as err:
        if S.REGISTRY[name].example is not None:
            raise
        pytest.skip(f"{name} needs register(..., example=<valid make kwargs>): {err}")
    _check_loop_equals_scan_and_contract_fields(strategy)
    _check_same_key_same_result_other_key_differs(strategy)
    _check_invalid_fitness_never_poisons_state_or_metrics(strategy, name)


def test_sweep_by_vmap_over_params_equals_separate_runs():
    strategy = small("openes")
    base = strategy.default_params()
    rates = jnp.array([0.01, 0.05, 0.2], jnp.float32)
    swept = jax.vmap(lambda lr: base.replace(learning_rate=lr))(rates)

    def run(params):
        state = strategy.init(jax.random.key(0), params, init_genome=jnp.ones(DIM))

        def body(state, k):
            genomes, state = strategy.ask(k, state)
            return strategy.tell(state, genomes, sphere(genomes))

        return jax.lax.scan(body, state, jax.random.split(jax.random.key(1), 4))[0].mean

    batched = jax.jit(jax.vmap(run))(swept)
    for i, lr in enumerate(rates):
        single = jax.jit(run)(base.replace(learning_rate=lr))
        np.testing.assert_allclose(batched[i], single, rtol=1e-5, atol=1e-6)
    assert not np.allclose(batched[0], batched[2])
