"""Plots of recorded network activity: state traces, spike rasters, synaptic
weights over time, decoded spike outputs against their target.

Inputs are the dicts of ``jaxevo.analysis.activity.record`` / ``Tapped.unpack``: name ->
array with a leading time axis. ``plot_activity`` draws one panel per field, choosing by
shape and content: 0/1 fields (Izhikevich ``spikes``, paper 003) as a raster, (T, N)
fields (CTRNN ``y``, PNN ``a``, Izhikevich ``v``, additive ``o``) as one line per neuron
(a heat map above ``max_traces`` neurons), (T, N, N) fields (the PNN's plastic ``w``,
paper 002 eq. 4) as the traces of the synapses that change most. ``plot_decoded`` is
paper 003's figure of the decoded output of a spiking sine generator against
``sin(phase)``. Matplotlib through ``Figure`` and the Agg canvas (no pyplot).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

MAX_TRACES = 16


def _figure(width: float, height: float, rows: int = 1):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height))
    FigureCanvasAgg(fig)
    axes = fig.subplots(rows, 1, squeeze=False, sharex=True)[:, 0]
    return fig, list(axes)


def _save(fig, path: str | Path | None):
    fig.tight_layout()
    if path is not None:
        fig.savefig(path, dpi=100)
    return fig


def _is_binary(x: np.ndarray) -> bool:
    finite = x[np.isfinite(x)]
    return finite.size > 0 and bool(np.all((finite == 0) | (finite == 1)))


def spike_raster(
    spikes: Any,
    ax,
    *,
    dt: float = 1.0,
    labels: Sequence[str] | None = None,
    colour: str = "k",
) -> None:
    """Draw a (T, N) 0/1 spike array on ``ax``: one row of ticks per neuron."""
    spikes = np.asarray(spikes)
    if spikes.ndim != 2:
        raise ValueError(f"spike_raster: spikes must be (T, N), got {spikes.shape}")
    n = spikes.shape[1]
    for k in range(n):
        times = np.flatnonzero(spikes[:, k] > 0) * dt
        ax.vlines(times, k + 0.6, k + 1.4, color=colour, lw=1.0)
    ax.set_ylim(0.4, n + 0.6)
    ax.set_yticks(np.arange(1, n + 1))
    ax.set_yticklabels(labels if labels is not None else [f"n{k}" for k in range(n)])


def weight_traces(
    w: Any,
    ax,
    *,
    dt: float = 1.0,
    top: int = 8,
    mask: Any = None,
) -> list[tuple[int, int]]:
    """Draw the ``top`` synapses of a (T, N, N) weight record that change most.

    Args:
        mask: (N, N) bool of the synapses to consider (default all).
    Returns:
        the drawn synapses as ``(i, j)`` (from j to i).
    """
    w = np.asarray(w, np.float64)
    if w.ndim != 3 or w.shape[1] != w.shape[2]:
        raise ValueError(f"weight_traces: w must be (T, N, N), got {w.shape}")
    span = np.nanmax(w, axis=0) - np.nanmin(w, axis=0)
    if mask is not None:
        span = np.where(np.asarray(mask, bool), span, -np.inf)
    order = np.argsort(-span, axis=None)[: max(int(top), 0)]
    chosen = [tuple(int(v) for v in np.unravel_index(k, span.shape)) for k in order]
    chosen = [ij for ij in chosen if np.isfinite(span[ij])]
    t = np.arange(w.shape[0]) * dt
    for i, j in chosen:
        ax.plot(t, w[:, i, j], lw=1.0, label=f"w[{i},{j}]")
    if chosen:
        ax.legend(fontsize=6, ncol=4, loc="upper left")
    return chosen


def plot_activity(
    activity: Mapping[str, Any],
    path: str | Path | None = None,
    *,
    fields: Sequence[str] | None = None,
    dt: float = 1.0,
    title: str = "",
    max_traces: int = MAX_TRACES,
    weight_mask: Any = None,
):
    """One panel per recorded field against time; returns the Figure.

    Args:
        activity: name -> array with a leading time axis (``record`` output).
        path: write a PNG here.
        fields: which fields, in order (default all of them, ``outputs`` last).
        dt: time per step (x axis unit).
        max_traces: lines per panel (more neurons: a heat map; weights: the
            ``max_traces`` synapses that change most).
        weight_mask: (N, N) bool of the synapses worth showing in a weight panel.
    """
    if fields is None:
        names = [k for k in activity if k != "outputs"]
        names += ["outputs"] if "outputs" in activity else []
    else:
        names = list(fields)
    missing = [n for n in names if n not in activity]
    if missing:
        raise ValueError(
            f"plot_activity: unknown fields {missing}; recorded: {sorted(activity)}"
        )
    if not names:
        raise ValueError("plot_activity: nothing to plot")
    fig, axes = _figure(8, 1.9 * len(names) + 0.4, rows=len(names))
    for ax, name in zip(axes, names, strict=True):
        x = np.asarray(activity[name], np.float64)
        if x.ndim == 1:
            x = x[:, None]
        t = np.arange(x.shape[0]) * dt
        if x.ndim == 3:
            weight_traces(x, ax, dt=dt, top=max_traces, mask=weight_mask)
        elif x.ndim != 2:
            raise ValueError(
                f"plot_activity: {name!r} has shape {x.shape}; want (T,), (T, N) or "
                "(T, N, N)"
            )
        elif _is_binary(x) and x.shape[1] <= 4 * max_traces:
            spike_raster(x, ax, dt=dt)
        elif x.shape[1] > max_traces:
            image = ax.imshow(
                x.T,
                aspect="auto",
                origin="lower",
                extent=(t[0], t[-1] + dt, -0.5, x.shape[1] - 0.5),
                interpolation="nearest",
            )
            fig.colorbar(image, ax=ax, pad=0.01)
        else:
            for k in range(x.shape[1]):
                ax.plot(t, x[:, k], lw=1.0, label=f"{k}")
            if x.shape[1] > 1:
                ax.legend(fontsize=6, ncol=min(x.shape[1], 8), loc="upper right")
        ax.set_ylabel(name)
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("step" if dt == 1.0 else "time")
    if title:
        axes[0].set_title(title)
    return _save(fig, path)


def plot_decoded(
    target: Any,
    output: Any,
    path: str | Path | None = None,
    *,
    inputs: Any = None,
    input_scale: float | None = None,
    title: str = "",
):
    """Decoded output of a spiking generator against its target (paper 003).

    Args:
        target, output: (T,) per-step target (e.g. ``sin(phase)``) and decoded output.
        inputs: optional (T,) input drawn dotted, divided by ``input_scale`` (default
            its maximum).
    """
    target, output = np.asarray(target), np.asarray(output)
    if target.shape != output.shape or target.ndim != 1:
        raise ValueError(
            f"plot_decoded: target and output must be (T,) arrays of one length, got "
            f"{target.shape} and {output.shape}"
        )
    fig, (ax,) = _figure(7, 3)
    t = np.arange(target.shape[0])
    ax.step(t, target, where="post", label="target")
    ax.step(t, output, where="post", label="decoded output")
    if inputs is not None:
        inputs = np.asarray(inputs, np.float64)
        scale = input_scale or (float(np.max(np.abs(inputs))) or 1.0)
        ax.plot(t, inputs / scale, "k:", lw=1, label=f"input / {scale:g}")
    ax.set_xlabel("step")
    ax.legend(fontsize=8, loc="lower left")
    ax.grid(True, alpha=0.3)
    ax.set_title(title)
    return _save(fig, path)
