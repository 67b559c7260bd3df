"""Model families baked as independent jobs (docs/atmosphere.md "Model families").

A family is one shard bake per combination of conditions, then one compression of all the
shards. The shards share nothing while they bake, so they run one after another here, or
— for families that outgrow one machine — on an existing distributed engine: pass a
``dask.distributed.Client`` (``pip install ./python[distributed]``). skysvd has no scheduler
of its own; Dask places the jobs, and the merge is the same :func:`skysvd.compress` either
way, so a family baked on a cluster is byte for byte the family baked serially.
"""

from __future__ import annotations

import itertools
import os
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple

CONDITION_NAMES = ("visibility_km", "ozone_du", "ground_albedo")


def family_conditions(grid: Mapping[str, Sequence[float]]) -> List[Dict[str, float]]:
    """Every combination of the ``grid``'s values ({name: values}, names among
    ``visibility_km``, ``ozone_du``, ``ground_albedo``), in the grid's order: the first is the
    family's default."""
    if not isinstance(grid, Mapping) or not grid:
        raise ValueError("grid must map condition names to lists of values")
    unknown = [k for k in grid if k not in CONDITION_NAMES]
    if unknown:
        raise ValueError(f"unknown condition {unknown[0]!r} (known: {', '.join(CONDITION_NAMES)})")
    names = list(grid)
    values = []
    for name in names:
        v = list(grid[name])
        if not v:
            raise ValueError(f"{name}: no values")
        values.append([float(x) for x in v])
    return [dict(zip(names, combo)) for combo in itertools.product(*values)]


def _shard_path(workdir: str, conditions: Dict[str, float]) -> str:
    label = "_".join(f"{k}{v:g}" for k, v in conditions.items())
    return os.path.join(workdir, f"shard_{label}.skytable")


def _bake_shard(job: Tuple[str, str, Dict[str, float], Dict[str, Any]]) -> Dict[str, Any]:
    """One shard (runs on whichever worker Dask gives it)."""
    from skysvd import bake  # imported on the worker

    path, atmosphere, conditions, options = job
    return bake(path, atmosphere, **options, **conditions)


def bake_family(
    output_path: "os.PathLike[str] | str",
    grid: Mapping[str, Sequence[float]],
    *,
    workdir: "os.PathLike[str] | str",
    atmosphere: str = "earth",
    client: Optional[Any] = None,
    bake_options: Optional[Mapping[str, Any]] = None,
    compress_options: Optional[Mapping[str, Any]] = None,
) -> Dict[str, Any]:
    """Bakes a model family of ``atmosphere`` over ``grid`` (e.g. ``{"visibility_km": [10,
    40, 200], "ozone_du": [250, 400]}``) into ``output_path``: one :func:`skysvd.bake` per
    combination (``bake_options`` as its keyword arguments) written to ``workdir`` — on the
    workers of ``client`` (a ``dask.distributed.Client``; ``workdir`` must then be a path they
    all share) or here one after another — then :func:`skysvd.compress` of the shards
    (``compress_options``). Returns ``{"shards": [paths], "bakes": [bake reports],
    "compress": report}``."""
    from skysvd import compress

    combos = family_conditions(grid)
    os.makedirs(os.fspath(workdir), exist_ok=True)
    jobs = [(_shard_path(os.fspath(workdir), c), atmosphere, c, dict(bake_options or {})) for c in combos]
    if client is None:
        bakes = [_bake_shard(j) for j in jobs]
    else:
        # pure=False: each job writes its file, so Dask must run it even if it looks cached.
        bakes = client.gather(client.map(_bake_shard, jobs, pure=False))
    shards = [j[0] for j in jobs]
    report = compress(shards, output_path, **dict(compress_options or {}))
    return {"shards": shards, "bakes": bakes, "compress": report}
