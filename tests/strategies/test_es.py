"""Evolution strategies: one-step parity with float64 NumPy references written from the
papers' equations, learning thresholds on standard functions, CMA-ES against pycma,
and the evosax adapter."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxevo.strategies as S
from tests.strategies.helpers import rastrigin, rosenbrock, run_scan, sphere

RTOL, ATOL = 2e-4, 2e-5  # float32 library vs float64 reference, a few steps


def _steps(strategy, params, x0, n_steps, key=0):
    """Run jaxevo for n steps; returns the states before each tell, genomes, fitness."""
    state = strategy.init(jax.random.key(key), params, init_genome=x0)
    record = []
    for k in jax.random.split(jax.random.key(key + 1), n_steps):
        genomes, state = strategy.ask(k, state)
        fitness = sphere(genomes - 0.5)
        record.append(
            (state, np.asarray(genomes, np.float64), np.asarray(fitness, np.float64))
        )
        state, _ = strategy.tell(state, genomes, fitness)
    return record, state


def _rank_desc(f):
    return np.argsort(np.argsort(-f, kind="stable"), kind="stable")


def _centred(f):
    n = f.size
    return (n - 1 - _rank_desc(f)) / (n - 1) - 0.5


# -------------------------------------------------------------- NumPy references
def test_openes_matches_numpy_reference_with_adam():
    es = S.make("openes", pop_size=10, genome_size=5)
    p = es.default_params().replace(
        sigma_decay=jnp.float32(0.9), weight_decay=jnp.float32(0.01)
    )
    record, final = _steps(es, p, jnp.ones(5), 3)
    m, sigma, lr = np.ones(5), 0.1, 0.05
    mom1, mom2 = np.zeros(5), np.zeros(5)
    for t, (_, x, f) in enumerate(record, start=1):
        eps = (x - m) / sigma
        g = _centred(f) @ eps / (10 * sigma) - 0.01 * m
        mom1 = 0.9 * mom1 + 0.1 * g
        mom2 = 0.999 * mom2 + 0.001 * g * g
        step = lr * (mom1 / (1 - 0.9**t)) / (np.sqrt(mom2 / (1 - 0.999**t)) + 1e-8)
        m, sigma = m + step, sigma * 0.9
    np.testing.assert_allclose(final.mean, m, rtol=RTOL, atol=ATOL)
    np.testing.assert_allclose(final.sigma, sigma, rtol=1e-6)
    # Antithetic: the second half mirrors the first.
    x = record[0][1]
    np.testing.assert_allclose(x[:5] - 1, -(x[5:] - 1), atol=1e-6)


def test_pgpe_matches_numpy_reference_with_clipup():
    es = S.make("pgpe", pop_size=8, genome_size=4)
    p = es.default_params()
    record, final = _steps(es, p, jnp.zeros(4), 3)
    m, sigma, v = np.zeros(4), np.full(4, 0.1), np.zeros(4)
    lr, mom, vmax, slr, smax = 0.05, 0.9, 0.1, 0.1, 0.2
    for _, x, f in record:
        u = _centred(f)
        eps = x[:4] - m
        grad_m = np.mean((u[:4] - u[4:]) / 2 * eps.T, axis=1)
        grad_s = np.mean(
            ((u[:4] + u[4:]) / 2 - u.mean()) * ((eps**2 - sigma**2) / sigma).T, axis=1
        )
        v = mom * v + lr * grad_m / np.linalg.norm(grad_m)
        if np.linalg.norm(v) > vmax:
            v = v * vmax / np.linalg.norm(v)
        m = m + v
        sigma = np.clip(sigma + slr * grad_s, sigma * (1 - smax), sigma * (1 + smax))
    np.testing.assert_allclose(final.mean, m, rtol=RTOL, atol=ATOL)
    np.testing.assert_allclose(final.sigma, sigma, rtol=RTOL, atol=ATOL)


def test_snes_matches_numpy_reference():
    es = S.make("snes", pop_size=8, genome_size=5)
    record, final = _steps(es, es.default_params(), jnp.ones(5), 3)
    n, d = 8, 5
    k = np.arange(1, n + 1)
    raw = np.maximum(0, np.log(n / 2 + 1) - np.log(k))
    util = raw / raw.sum() - 1 / n
    eta_s = (3 + np.log(d)) / (5 * np.sqrt(d))
    mu, sigma = np.ones(d), np.ones(d)
    for _, x, f in record:
        u = util[_rank_desc(f)]
        z = (x - mu) / sigma
        mu = mu + sigma * (u @ z)
        sigma = sigma * np.exp(eta_s / 2 * (u @ (z**2 - 1)))
    np.testing.assert_allclose(final.mean, mu, rtol=RTOL, atol=ATOL)
    np.testing.assert_allclose(final.sigma, sigma, rtol=RTOL, atol=ATOL)


def _cma_constants(lam, n):
    """Hansen 2016, Table 1 (written again here, independently of the library)."""
    mu = lam // 2
    wp = np.log((lam + 1) / 2) - np.log(np.arange(1, lam + 1))
    mueff = wp[:mu].sum() ** 2 / (wp[:mu] ** 2).sum()
    mueff_neg = wp[mu:].sum() ** 2 / (wp[mu:] ** 2).sum()
    c1 = 2 / ((n + 1.3) ** 2 + mueff)
    cmu = min(1 - c1, 2 * (mueff - 2 + 1 / mueff) / ((n + 2) ** 2 + mueff))
    cs = (mueff + 2) / (n + mueff + 5)
    ds = 1 + 2 * max(0, np.sqrt((mueff - 1) / (n + 1)) - 1) + cs
    cc = (4 + mueff / n) / (n + 4 + 2 * mueff / n)
    amin = min(
        1 + c1 / cmu, 1 + 2 * mueff_neg / (mueff + 2), (1 - c1 - cmu) / (n * cmu)
    )
    w = np.where(wp >= 0, wp / wp[wp >= 0].sum(), amin * wp / -wp[wp < 0].sum())
    chi = np.sqrt(n) * (1 - 1 / (4 * n) + 1 / (21 * n * n))
    return w, mueff, c1, cmu, cs, ds, cc, chi


def test_cmaes_matches_numpy_reference_of_hansen_2016():
    lam, n = 8, 4
    es = S.make("cmaes", pop_size=lam, genome_size=n)
    p = es.default_params().replace(sigma_init=jnp.float32(0.5))
    record, final = _steps(es, p, jnp.ones(n), 4)
    w, mueff, c1, cmu, cs, ds, cc, chi = _cma_constants(lam, n)
    np.testing.assert_allclose(p.weights, w, rtol=1e-6)
    m, sigma = np.ones(n), 0.5
    ps, pc, C = np.zeros(n), np.zeros(n), np.eye(n)
    for g, (state, x, f) in enumerate(record):
        np.testing.assert_allclose(state.C, C, rtol=RTOL, atol=ATOL)
        evals, B = np.linalg.eigh(C)
        invsqrt = B @ np.diag(evals**-0.5) @ B.T
        order = np.argsort(-f, kind="stable")
        y = (x[order] - m) / sigma
        yw = w[: lam // 2] @ y[: lam // 2]
        m = m + sigma * yw
        ps = (1 - cs) * ps + np.sqrt(cs * (2 - cs) * mueff) * invsqrt @ yw
        sigma = sigma * np.exp(cs / ds * (np.linalg.norm(ps) / chi - 1))
        hs = (
            np.linalg.norm(ps) / np.sqrt(1 - (1 - cs) ** (2 * (g + 1)))
            < (1.4 + 2 / (n + 1)) * chi
        )
        pc = (1 - cc) * pc + hs * np.sqrt(cc * (2 - cc) * mueff) * yw
        wo = np.array(
            [
                wi if wi >= 0 else wi * n / np.sum((invsqrt @ yi) ** 2)
                for wi, yi in zip(w, y, strict=True)
            ]
        )
        C = (
            (1 + c1 * (1 - hs) * cc * (2 - cc) - c1 - cmu * w.sum()) * C
            + c1 * np.outer(pc, pc)
            + cmu * (wo[:, None] * y).T @ y
        )
    np.testing.assert_allclose(final.mean, m, rtol=RTOL, atol=ATOL)
    np.testing.assert_allclose(final.sigma, sigma, rtol=RTOL)
    np.testing.assert_allclose(final.p_sigma, ps, rtol=RTOL, atol=ATOL)
    np.testing.assert_allclose(final.p_c, pc, rtol=RTOL, atol=ATOL)
    np.testing.assert_allclose(final.C, C, rtol=RTOL, atol=ATOL)
    B, D = np.asarray(final.B, np.float64), np.asarray(final.D, np.float64)
    np.testing.assert_allclose(B @ np.diag(D**2) @ B.T, C, rtol=1e-3, atol=1e-5)


def test_sep_cmaes_matches_numpy_reference_of_ros_hansen_2008():
    lam, n = 8, 5
    es = S.make("sep-cmaes", pop_size=lam, genome_size=n)
    p = es.default_params().replace(sigma_init=jnp.float32(0.5))
    record, final = _steps(es, p, jnp.ones(n), 4)
    w, mueff, c1, cmu, cs, ds, cc, chi = _cma_constants(lam, n)
    w = np.maximum(w, 0)
    c1s = c1 * (n + 2) / 3
    cmus = min(1 - c1s, cmu * (n + 2) / 3)
    m, sigma, ps, pc, c = np.ones(n), 0.5, np.zeros(n), np.zeros(n), np.ones(n)
    for g, (_, x, f) in enumerate(record):
        y = (x[np.argsort(-f, kind="stable")] - m) / sigma
        yw = w @ y
        m = m + sigma * yw
        ps = (1 - cs) * ps + np.sqrt(cs * (2 - cs) * mueff) * yw / np.sqrt(c)
        sigma = sigma * np.exp(cs / ds * (np.linalg.norm(ps) / chi - 1))
        hs = (
            np.linalg.norm(ps) / np.sqrt(1 - (1 - cs) ** (2 * (g + 1)))
            < (1.4 + 2 / (n + 1)) * chi
        )
        pc = (1 - cc) * pc + hs * np.sqrt(cc * (2 - cc) * mueff) * yw
        c = (
            (1 + c1s * (1 - hs) * cc * (2 - cc) - c1s - cmus) * c
            + c1s * pc**2
            + cmus * w @ y**2
        )
    np.testing.assert_allclose(final.mean, m, rtol=RTOL, atol=ATOL)
    np.testing.assert_allclose(final.sigma, sigma, rtol=RTOL)
    np.testing.assert_allclose(final.C, c, rtol=RTOL, atol=ATOL)


# ------------------------------------------------------------------ learning
# Each threshold is set from bench/learning_margins.py (the named probe, 20 seeds
# 1000-1019 that the tests do not run) so that another CPU's last bits cannot flip it.
TEST_SEEDS = (0, 1, 2)


def _gens_to(curve, target):
    """1-based generation where the (maximised) curve first reaches -target, or inf."""
    hit = np.nonzero(-np.asarray(curve) < target)[0]
    return hit[0] + 1 if hit.size else math.inf


def _vrun(strategy, params, fn, gens, x0, seeds):
    """One run per seed, vmapped; returns (final states, best_so_far curves)."""

    def one(k):
        state, metrics = run_scan(strategy, params, fn, gens, k, init_genome=x0)
        return state, metrics["best_so_far"]

    keys = jax.vmap(jax.random.key)(jnp.asarray(seeds, jnp.uint32))
    return jax.jit(jax.vmap(one))(keys)


def openes_sphere_final(seeds):
    """OpenES, 10-d sphere, pop 40, 150 generations from ones (f = 10), sigma 0.1
    decaying 0.99 / generation to 0.01, Adam lr 0.05 decaying 0.99: per seed the worse
    of f(mean) and the best sampled f."""
    es = S.make("openes", pop_size=40, genome_size=10)
    p = es.default_params().replace(
        sigma_decay=jnp.float32(0.99),
        sigma_min=jnp.float32(0.01),
        lr_decay=jnp.float32(0.99),
    )
    state, best = _vrun(es, p, sphere, 150, jnp.ones(10), seeds)
    return np.maximum(-np.asarray(sphere(state.mean)), -np.asarray(best[:, -1]))


@pytest.mark.learning
def test_openes_reaches_5e_minus_3_on_10d_sphere():
    """f < 5e-3 (from 10) on every seed. The best sampled f cannot go far below
    D * sigma_min^2 = 1e-3, so the probe openes-sphere (seeds 1000-1019) ends at
    5.0e-4 - 1.4e-3, median 8.6e-4: 1e-3 would fail a quarter of the seeds."""
    values = openes_sphere_final(TEST_SEEDS)
    assert (values < 5e-3).all(), values


def cmaes_rosenbrock_final(seeds):
    """CMA-ES, 10-d Rosenbrock, pop 10, sigma 0.5 from zeros, 1000 generations: best f
    per seed (a run that falls into the local minimum near (-1, 1, ...) ends at ~3.99)."""
    es = S.make("cmaes", pop_size=10, genome_size=10)
    p = es.default_params().replace(sigma_init=jnp.float32(0.5))
    _, best = _vrun(es, p, rosenbrock, 1000, jnp.zeros(10), seeds)
    return -np.asarray(best[:, -1])


def cmaes_rastrigin_final(seeds):
    """CMA-ES, 10-d Rastrigin, pop 100, sigma 2 from 3s, 300 generations: best f per
    seed (random points score ~100+)."""
    es = S.make("cmaes", pop_size=100, genome_size=10)
    p = es.default_params().replace(sigma_init=jnp.float32(2.0))
    _, best = _vrun(es, p, rastrigin, 300, jnp.full((10,), 3.0), seeds)
    return -np.asarray(best[:, -1])


@pytest.mark.learning
def test_cmaes_rosenbrock_and_rastrigin():
    """Rosenbrock: pop-10 CMA-ES lands in the local minimum (f = 3.987) on some seeds
    (probe cmaes-rosenbrock, seeds 1000-1019: 18 of 20 reach 0, two end at 3.987), so
    at least 3 of 6 seeds must reach 1e-6 (fails with probability 0.13 % at p = 0.9)
    and none may end above the local minimum; Rastrigin: every seed below 6 (probe
    cmaes-rastrigin: 0 - 3.98, median 1.49; values come in steps of about 1)."""
    rosen = cmaes_rosenbrock_final((0, 1, 2, 3, 4, 5))
    assert (rosen < 1e-6).sum() >= 3, rosen
    assert (rosen < 4.5).all(), rosen  # the local minimum is the worst outcome
    rast = cmaes_rastrigin_final(TEST_SEEDS)
    assert (rast < 6.0).all(), rast


MORE_ES = {
    "snes-sphere": ("snes", {}, {}, 150),
    "sep-cmaes-sphere": ("sep-cmaes", {}, {"sigma_init": 0.5}, 150),
    "pgpe-sphere": ("pgpe", {}, {"learning_rate": 0.02, "max_speed": 0.04}, 300),
    "pgpe-adam-sphere": ("pgpe", {"optimizer": "adam"}, {"learning_rate": 0.05}, 300),
}


def more_es_sphere_final(seeds, case):
    """Sphere 10-d from ones, pop 20, the case's generations: per seed the worse of the
    search distribution's mean and the best-so-far."""
    name, options, overrides, gens = MORE_ES[case]
    es = S.make(name, pop_size=20, genome_size=10, **options)
    p = es.default_params().replace(**{k: jnp.float32(v) for k, v in overrides.items()})
    state, best = _vrun(es, p, sphere, gens, jnp.ones(10), seeds)
    return np.maximum(-np.asarray(sphere(state.mean)), -np.asarray(best[:, -1]))


@pytest.mark.learning
@pytest.mark.parametrize(
    ("case", "threshold"),
    [
        ("snes-sphere", 1e-6),
        ("sep-cmaes-sphere", 1e-8),
        ("pgpe-sphere", 5e-2),
        ("pgpe-adam-sphere", 1e-3),
    ],
)
def test_more_es_thresholds_on_10d_sphere(case, threshold):
    """Every seed below the threshold. Probes of the same names, seeds 1000-1019, worst
    seed: snes 2.3e-8 (threshold 1e-6), sep-cmaes 3.8e-15 (1e-8), pgpe-adam 9.2e-5
    (1e-3); plain pgpe 1.3e-2 on one seed of 20 (median 5.1e-3), so its threshold is
    5e-2."""
    values = more_es_sphere_final(TEST_SEEDS, case)
    assert (values < threshold).all(), values


def test_cmaes_lazy_eigendecomposition_interval():
    """Hansen 2016, B.2: with lazy_eigen, B and D are refreshed every
    max(1, floor(1 / (10 n (c_1 + c_mu)))) generations (2 for n = 100, pop 10)."""
    es = S.make("cmaes", pop_size=10, genome_size=100, lazy_eigen=True)
    p = es.default_params()
    interval = max(1, math.floor(1 / (10 * 100 * (float(p.c_1) + float(p.c_mu)))))
    assert interval == 2
    state = es.init(jax.random.key(0), p, init_genome=jnp.ones(100))
    for g, k in enumerate(jax.random.split(jax.random.key(1), 4)):
        genomes, new = es.ask(k, state)
        new, _ = es.tell(new, genomes, sphere(genomes))
        assert not np.allclose(new.C, state.C)
        refreshed = (g + 1) % interval == 0
        assert np.array_equal(new.B, state.B) != refreshed
        if refreshed:
            B, D = np.asarray(new.B, np.float64), np.asarray(new.D, np.float64)
            np.testing.assert_allclose(B @ np.diag(D**2) @ B.T, new.C, atol=1e-5)
        state = new


def cmaes_sphere_generations(seeds):
    """CMA-ES, 10-d sphere, pop 10, sigma0 0.5, x0 = ones, 300 generations: per seed the
    generations to best f < 1e-8 (inf if never)."""
    es = S.make("cmaes", pop_size=10, genome_size=10)
    p = es.default_params().replace(sigma_init=jnp.float32(0.5))
    _, best = _vrun(es, p, sphere, 300, jnp.ones(10), seeds)
    return np.asarray([_gens_to(b, 1e-8) for b in np.asarray(best)], np.float64)


@pytest.mark.learning
def test_cmaes_sphere_and_convergence_like_pycma():
    """6 seeds: every run reaches best f < 1e-8 within 300 generations, and the median
    generations to 1e-8 is within a factor 1.5 of pycma's on the same problem (probe
    cmaes-sphere-generations, seeds 1000-1019: 120 - 147, median 131.5; pycma about
    130)."""
    cma = pytest.importorskip("cma")
    ours = cmaes_sphere_generations((0, 1, 2, 3, 4, 5))
    assert max(ours) <= 300, ours
    theirs = []
    for seed in range(1, 7):
        opts = {"popsize": 10, "seed": seed, "verbose": -9, "tolfun": 0, "tolx": 0}
        ref = cma.CMAEvolutionStrategy(np.ones(10), 0.5, opts)
        while ref.countiter < 300:
            xs = ref.ask()
            fs = [float(np.sum(np.square(x))) for x in xs]
            ref.tell(xs, fs)
            if min(fs) < 1e-8:
                break
        theirs.append(ref.countiter)
    ratio = np.median(ours) / np.median(theirs)
    assert 1 / 1.5 < ratio < 1.5, (ours, theirs)


# ------------------------------------------------------------------ evosax adapter
def evosax_snes_sphere_final(seeds):
    """evosax's SNES through the adapter, 10-d sphere from ones, pop 16, std 0.5, 150
    generations: per seed the worse of f(mean) and the best-so-far f."""
    es = S.make("evosax", pop_size=16, genome_size=10, algorithm="SNES")
    inner = es.default_params().inner.replace(std_init=jnp.float32(0.5))
    params = S.EvosaxParams(inner=inner)

    def one(k):
        state, metrics = run_scan(es, params, sphere, 150, k, init_genome=jnp.ones(10))
        return -sphere(state.inner.mean[None])[0], metrics["best_so_far"][-1]

    keys = jax.vmap(jax.random.key)(jnp.asarray(seeds, jnp.uint32))
    f_mean, best = jax.jit(jax.vmap(one))(keys)
    return np.maximum(-np.asarray(f_mean), -np.asarray(best))


@pytest.mark.learning
def test_evosax_adapter_minimises_through_our_maximising_contract():
    """Maximising -sphere through evosax's minimiser drives the distribution to 0:
    f < 1e-5 on every seed (probe evosax-snes-sphere, seeds 1000-1019: all reach
    f = 0 in float32)."""
    pytest.importorskip("evosax")
    assert (evosax_snes_sphere_final(TEST_SEEDS) < 1e-5).all()


def test_evosax_adapter_needs_evosax_message(monkeypatch):
    import builtins

    from jaxevo.strategies import evosax_adapter

    real_import = builtins.__import__

    def fake_import(name, *args, **kwargs):
        if name.startswith("evosax"):
            raise ImportError("no evosax")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", fake_import)
    with pytest.raises(ImportError, match="pip install evosax"):
        evosax_adapter.import_evosax()
