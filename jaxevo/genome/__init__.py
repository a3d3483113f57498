"""Genome encodings: real vectors with ranges, bit strings, padded masked graphs.

A genome is what strategies evolve; decoding turns it into
the params of a ``jaxevo.nets`` network:

- ``RealEncoding`` (real.py): any params pytree with ranges <-> one flat float32 vector.
- ``BitEncoding`` (bits.py): n bits per parameter, plain or Gray, linear or tabled, with
  the paper-002 layouts ``paper002_ctrnn_bits`` (325 bits) and ``paper002_pnn_bits``
  (60 bits).
- ``GenomeMap`` / ``Policy`` (controller.py): normalised genomes <-> a net's params, and
  controllers as ``init`` / ``step`` pairs; ``additive_encoding``, ``ctrnn_encoding``.
- ``GraphGenome`` / ``GraphSpec`` (graph.py): fixed ``max_nodes`` slots with node and
  connection masks and per-node parameters, decoding into any of the four dynamics.
"""

from jaxevo.genome.bits import (
    PNN_RATES,
    PNN_RULES,
    PNN_SIGNS,
    BitEncoding,
    BitField,
    bits_to_level,
    gray_decode_bits,
    gray_encode,
    level_to_bits,
    paper002_ctrnn_bits,
    paper002_pnn_bits,
)
from jaxevo.genome.controller import (
    RECURRENCES,
    GenomeMap,
    Policy,
    active_connections,
    additive_encoding,
    additive_weight_mask,
    ctrnn_encoding,
)
from jaxevo.genome.graph import (
    BIAS,
    DYNAMICS,
    HIDDEN,
    INPUT,
    NODE_DEFAULTS,
    NODE_FIELDS,
    OUTPUT,
    ROLE_NAMES,
    BiasInput,
    GraphGenome,
    GraphSpec,
    MaskedPNN,
    MaskedPNNParams,
    effective_weights,
    embed_graph,
    graph_to_vector,
    graph_vector_size,
    is_consistent,
    link_mask,
    live_nodes,
    n_connections,
    n_hidden,
    neuron_slots,
    output_indices,
    prune,
    slot_map,
    to_additive,
    to_ctrnn,
    to_izhikevich,
    to_net,
    to_pnn,
    vector_to_graph,
    violations,
)
from jaxevo.genome.real import RealEncoding

__all__ = [
    "RECURRENCES",
    "GenomeMap",
    "Policy",
    "active_connections",
    "additive_encoding",
    "additive_weight_mask",
    "ctrnn_encoding",
    "BIAS",
    "DYNAMICS",
    "HIDDEN",
    "INPUT",
    "NODE_DEFAULTS",
    "NODE_FIELDS",
    "OUTPUT",
    "PNN_RATES",
    "PNN_RULES",
    "PNN_SIGNS",
    "ROLE_NAMES",
    "BiasInput",
    "BitEncoding",
    "BitField",
    "GraphGenome",
    "GraphSpec",
    "MaskedPNN",
    "MaskedPNNParams",
    "RealEncoding",
    "bits_to_level",
    "effective_weights",
    "embed_graph",
    "graph_to_vector",
    "graph_vector_size",
    "gray_decode_bits",
    "gray_encode",
    "is_consistent",
    "level_to_bits",
    "link_mask",
    "live_nodes",
    "n_connections",
    "n_hidden",
    "neuron_slots",
    "output_indices",
    "paper002_ctrnn_bits",
    "paper002_pnn_bits",
    "prune",
    "slot_map",
    "to_additive",
    "to_ctrnn",
    "to_izhikevich",
    "to_net",
    "to_pnn",
    "vector_to_graph",
    "violations",
]
