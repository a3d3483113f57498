"""Neural dynamics of the papers as pure ``init`` / ``step`` pairs.

- ``CTRNN``: forward-Euler continuous-time recurrent network (paper 002 eq. 2; Beer
  variant).
- ``PNN``: plastic network with four Hebb rules and a bias neuron (paper 002 eq. 3-4).
- ``Izhikevich``: spiking neurons, Izhikevich (2003) integration (paper 003).
- ``Additive``: discrete-time additive tanh / sigmoid / linear network with input buffers
  (paper 000 ENS3; Elman and feed-forward nets as special cases).
- ``MLP``: feed-forward multilayer perceptron (QDax's policy; ReLU hidden, tanh out).
- ``decode``: motor mappings and spike-window decoding (papers 000, 002, 003).

All follow the contract of ``jaxevo.nets.base``; ``make(name, **kwargs)`` builds one by
name and ``rollout`` runs one over an input sequence with ``lax.scan``.
"""

from __future__ import annotations

import dataclasses
from typing import Any

from jaxevo.nets.additive import (
    ACTIVATIONS,
    Additive,
    AdditiveParams,
    AdditiveState,
)
from jaxevo.nets.base import ACCELERATOR_UNROLL, Network, default_unroll, rollout
from jaxevo.nets.ctrnn import CTRNN, CTRNN_VARIANTS, CTRNNParams, CTRNNState
from jaxevo.nets.decode import (
    LOCOMOTION_TABLE,
    SINE_TABLE,
    binary_direction,
    bits_to_index,
    centered_speed,
    decode_table,
    rectify,
    spike_bits,
    spike_window,
)
from jaxevo.nets.izhikevich import (
    IZHIKEVICH_PRESETS,
    Izhikevich,
    IzhikevichParams,
    IzhikevichState,
)
from jaxevo.nets.mlp import MLP, MLP_ACTIVATIONS, MLPParams, MLPState
from jaxevo.nets.pnn import PNN, PNN_ETA_VALUES, PNN_RULES, PNNParams, PNNState

NETWORKS: dict[str, type] = {
    "ctrnn": CTRNN,
    "pnn": PNN,
    "izhikevich": Izhikevich,
    "additive": Additive,
    "mlp": MLP,
}


def make(name: str, **kwargs: Any) -> Network:
    """Build a network spec by registry name, e.g. ``make("ctrnn", n_neurons=5, n_inputs=6)``.

    Raises:
      ValueError: unknown name (the valid names are listed) or unknown / missing
        keyword arguments (the spec's fields are listed).
    """
    if name not in NETWORKS:
        raise ValueError(f"unknown network {name!r}; choose one of {sorted(NETWORKS)}")
    cls = NETWORKS[name]
    fields = [f.name for f in dataclasses.fields(cls)]
    unknown = sorted(set(kwargs) - set(fields))
    if unknown:
        raise ValueError(
            f"make({name!r}): unknown argument(s) {unknown}; valid ones are {fields}"
        )
    required = [
        f.name
        for f in dataclasses.fields(cls)
        if f.default is dataclasses.MISSING and f.name not in kwargs
    ]
    if required:
        raise ValueError(f"make({name!r}): missing required argument(s) {required}")
    return cls(**kwargs)


__all__ = [
    "ACCELERATOR_UNROLL",
    "ACTIVATIONS",
    "CTRNN",
    "CTRNN_VARIANTS",
    "IZHIKEVICH_PRESETS",
    "LOCOMOTION_TABLE",
    "MLP",
    "MLP_ACTIVATIONS",
    "MLPParams",
    "MLPState",
    "NETWORKS",
    "PNN",
    "PNN_ETA_VALUES",
    "PNN_RULES",
    "SINE_TABLE",
    "Additive",
    "AdditiveParams",
    "AdditiveState",
    "CTRNNParams",
    "CTRNNState",
    "Izhikevich",
    "IzhikevichParams",
    "IzhikevichState",
    "Network",
    "PNNParams",
    "PNNState",
    "binary_direction",
    "bits_to_index",
    "centered_speed",
    "decode_table",
    "default_unroll",
    "make",
    "rectify",
    "rollout",
    "spike_bits",
    "spike_window",
]
