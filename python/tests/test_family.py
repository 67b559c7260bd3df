"""A model family baked as independent shard jobs: serially, and on a local Dask cluster of two
worker processes (an existing distributed engine; skysvd schedules nothing itself). The merged
models must be byte for byte the same."""

import pytest
from dask.distributed import Client, LocalCluster

import skysvd

GRID = {"ground_albedo": [0.0, 0.5, 1.0]}
BAKE = dict(orders=2, altitudes=3, sun_elevations=4, sky_map=(8, 8), aerial_grid=None)
COMPRESS = dict(offgrid_skies=0)


def test_a_family_bakes_the_same_on_a_dask_cluster(tmp_path):
    serial = skysvd.bake_family(tmp_path / "serial.skysvd", GRID, workdir=tmp_path / "serial", atmosphere="rayleigh",
                                bake_options=BAKE, compress_options=COMPRESS)
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster, \
            Client(cluster) as client:
        dist = skysvd.bake_family(tmp_path / "dask.skysvd", GRID, workdir=tmp_path / "dask", atmosphere="rayleigh",
                                  client=client, bake_options=BAKE, compress_options=COMPRESS)
    assert len(dist["shards"]) == 3
    for a, b in zip(serial["shards"], dist["shards"]):
        assert open(a, "rb").read() == open(b, "rb").read()
    assert (tmp_path / "serial.skysvd").read_bytes() == (tmp_path / "dask.skysvd").read_bytes()
    family = skysvd.Model.load(tmp_path / "dask.skysvd")
    assert family.condition_axes == {"ground_albedo": [0.0, 0.5, 1.0]}
    assert family.conditions["ground_albedo"] == 0.0  # the first combination


def test_bad_family_grids_say_why(tmp_path):
    with pytest.raises(ValueError, match="unknown condition 'haze'"):
        skysvd.bake_family(tmp_path / "x.skysvd", {"haze": [1, 2]}, workdir=tmp_path)
    with pytest.raises(ValueError, match="ozone_du: no values"):
        skysvd.bake_family(tmp_path / "x.skysvd", {"ozone_du": []}, workdir=tmp_path)
    with pytest.raises(ValueError, match="ground_albedo: 2 is outside 0..=1"):
        skysvd.bake_family(tmp_path / "x.skysvd", {"ground_albedo": [0.0, 2.0]}, workdir=tmp_path / "bad",
                           atmosphere="rayleigh", bake_options=BAKE, compress_options=COMPRESS)
    assert not (tmp_path / "x.skysvd").exists()
