"""QD / MO strategies through the runner: descriptors reach ``tell`` through the vmaps
over sweep points and replications, an interrupted CVT-MAP-Elites run resumes
bit-exactly (archive and centroids in the checkpointed state), the run directory holds
the final archive and its plots, ``jaxevo show`` lists the QD metrics and plots, and a
task without descriptors is refused in one line."""

from __future__ import annotations

import numpy as np
import pytest

from jaxevo.cli import main
from jaxevo.runner import evolve, resume, rundir
from tests.cli_checks import expect_error

KW = dict(
    generations=6, pop_size=8, seeds=2, chunk=3, strategy="cvt-map-elites",
    strategy_options={"n_centroids": 12, "cvt_samples": 200, "min_fitness": -4.0},
    sweep={"strategy.mutation_sigma": ["0.05", "0.3"]},
)  # fmt: skip


class _StopAfter:
    def __init__(self, generation):
        self.generation = generation

    def __call__(self, info):
        if info.generation >= self.generation:
            raise KeyboardInterrupt


@pytest.fixture(scope="module")
def full_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("qd") / "run"
    return evolve("toy-qd", out=out, **KW), out


def test_interrupted_qd_run_resumes_bit_exactly(full_run, tmp_path):
    result, out = full_run
    cut = tmp_path / "run"
    with pytest.raises(KeyboardInterrupt):
        evolve("toy-qd", out=cut, callbacks=[_StopAfter(3)], **KW)
    resumed = resume(cut)
    for name in result.metrics:
        assert np.array_equal(result.metrics[name], resumed.metrics[name]), name
    a = rundir.read_archive(out / rundir.ARCHIVE)
    b = rundir.read_archive(cut / rundir.ARCHIVE)
    assert set(a) == set(b)
    for name in a:
        assert np.array_equal(a[name], b[name]), name


def test_qd_run_directory_metrics_archive_and_show(full_run, capsys):
    result, out = full_run
    names, metrics = rundir.read_metrics(out / rundir.METRICS)
    for name in ("qd_score", "coverage", "max_fitness", "archive_size"):
        assert f"strategy_{name}" in names
    archive = rundir.read_archive(out / rundir.ARCHIVE)
    assert archive["fitness"].shape == (2, 2, 12)  # (sweep points, seeds, cells)
    filled = archive["filled"]
    # the last logged coverage and QD score are those of the saved archive
    np.testing.assert_allclose(metrics["strategy_coverage"][-1], filled.mean(-1))
    qd = np.where(filled, archive["fitness"] + 4.0, 0.0).sum(-1)
    np.testing.assert_allclose(metrics["strategy_qd_score"][-1], qd, rtol=1e-5)
    # each replication's centroids come from its own init key; sweep points share them
    c = archive["centroids"]
    assert not np.array_equal(c[0, 0], c[0, 1]) and np.array_equal(c[0], c[1])
    assert float(result.states.params.mutation_sigma[1, 0]) == pytest.approx(0.3)
    for plot in ("archive.png", "qd.png", "fitness.png"):
        assert (out / rundir.PLOTS / plot).stat().st_size > 1000
    (out / rundir.PLOTS / "archive.png").unlink()
    assert main(["show", str(out)]) == 0
    text = capsys.readouterr().out
    assert "qd score" in text and "coverage" in text
    assert f"plot: {out / rundir.PLOTS / 'archive.png'}" in text
    assert (out / rundir.PLOTS / "archive.png").is_file()  # show drew the missing one


def test_strategy_needing_descriptors_refuses_a_task_without(tmp_path, capsys):
    expect_error(
        capsys,
        ["run", "toy-reach", "--strategy", "map-elites", "--out", tmp_path / "r"],
        "needs behaviour descriptors: task 'toy-reach' returns no",
    )
    with pytest.raises(ValueError, match="descriptor bounds have 3 dimension"):
        evolve(
            "toy-qd", strategy="map-elites", generations=1, pop_size=4,
            strategy_options={"descriptor_low": (0, 0, 0),
                              "descriptor_high": (1, 1, 1), "cells": 2},
        )  # fmt: skip


@pytest.mark.learning
def test_nsga2_through_the_runner_improves_the_front_and_resumes(tmp_path):
    """NSGA-II on toy-qd's two ZDT1 objectives through ``evolve``: the objectives reach
    ``tell`` through the replication vmap, the hypervolume metric is logged per
    generation and grows, the Pareto plot is drawn, and a cut run resumes bit-exactly.

    Hypervolume of the first front, reference (-1.1, -11): measured with these settings
    and ``seeds=20`` (AVX2 and SSE4_2 alike), generation 0 7.0-9.0 (16 random genomes),
    gain over the 8 generations min 1.38, median 1.80, 20 of 20 > 0. Asserted: a gain
    > 0.5 in each of the 2 replications run here."""
    kw = dict(
        generations=8, pop_size=16, seeds=2, chunk=4, strategy="nsga2",
        strategy_options={"hv_reference": (-1.1, -11.0)},
    )  # fmt: skip
    out = tmp_path / "run"
    result = evolve("toy-qd", out=out, **kw)
    names, metrics = rundir.read_metrics(out / rundir.METRICS)
    assert "strategy_hypervolume" in names
    hv = np.asarray(result.metrics["strategy_hypervolume"])[:, 0]  # (gens, seeds)
    assert hv.shape == (8, 2) and np.all(np.isfinite(hv))
    assert np.all(hv[-1] - hv[0] > 0.5), hv
    assert (out / rundir.PLOTS / "pareto.png").stat().st_size > 1000
    cut = tmp_path / "cut"
    with pytest.raises(KeyboardInterrupt):
        evolve("toy-qd", out=cut, callbacks=[_StopAfter(4)], **kw)
    resumed = resume(cut)
    for name in result.metrics:
        assert np.array_equal(result.metrics[name], resumed.metrics[name]), name
