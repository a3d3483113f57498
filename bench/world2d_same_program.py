"""Proof that the single-robot world compiles to the same program as before ``Swarm``.

Lowers the jitted, vmapped ``bench/world2d.py`` rollout (``World``, 8 robots) for three
configs (the benchmark's, ``unroll_max=0``, and table IR + camera + noise) to StableHLO
text without debug info, in this tree and in another checkout given as ``BASE`` (e.g.
``git archive <commit> jaxevo bench | tar -x -C /tmp/base``), each in its own process,
and says whether the texts are byte-identical (then speed and results are too)::

    python bench/world2d_same_program.py /tmp/base
"""

from __future__ import annotations

import dataclasses
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parents[1]


def lower(root: str, out: str) -> None:
    """Write the lowered programs of the checkout at ``root`` to ``out``."""
    sys.path.insert(0, root)
    import jax

    import jaxevo
    from bench import world2d as B
    from jaxevo.envs import world2d as w2

    if not Path(jaxevo.__file__).resolve().is_relative_to(Path(root).resolve()):
        raise ValueError(f"{root}: imported jaxevo from {jaxevo.__file__} instead")
    params = w2.make_params(B.bench_arena(), w2.khepera())
    configs = (
        B.CONFIG,
        dataclasses.replace(B.CONFIG, unroll_max=0),
        w2.WorldConfig(camera=True, noise="uniform", ir_model="table"),
    )
    texts = []
    for config in configs:
        rollout = jax.jit(
            jax.vmap(B.make_rollout(w2.World(config)), in_axes=(0, 0, None))
        )
        nets = B.ctrnn_params(jax.random.key(0), 8)
        keys = jax.random.split(jax.random.key(1), 8)
        texts.append(rollout.lower(keys, nets, params).as_text(debug_info=False))
    Path(out).write_text("\n".join(texts))


def main(argv=None) -> bool:
    """Compare this tree with BASE; returns True when the programs are identical."""
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) == 3 and argv[0] == "--lower":
        lower(argv[1], argv[2])
        return True
    if len(argv) != 1:
        raise SystemExit("usage: python bench/world2d_same_program.py BASE_CHECKOUT")
    with tempfile.TemporaryDirectory() as tmp:
        outs = []
        for i, root in enumerate((argv[0], str(HERE))):
            out = str(Path(tmp) / f"{i}.txt")
            subprocess.run([sys.executable, __file__, "--lower", root, out], check=True)
            outs.append(Path(out).read_bytes())
    same = outs[0] == outs[1]
    print(
        f"single-robot World rollout, 3 configs: {len(outs[0])} vs {len(outs[1])} "
        f"bytes of StableHLO, {'identical' if same else 'DIFFERENT'}"
    )
    return same


if __name__ == "__main__":
    main()
