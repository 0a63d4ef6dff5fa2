"""Runs in bricks on Dask (octomesh.distributed): the stitched mesh is octomesh.mesh()'s,
to the byte, for 1, 8 and 64 bricks, serially and on a LocalCluster of two worker
processes; a failed brick's error reaches the caller."""
import dataclasses
import os

import numpy as np
import pytest

import octomesh
import octomesh.distributed as od

from conftest import MODELS, box


def same(a, b):
    assert np.array_equal(a.vertices, b.vertices)
    assert np.array_equal(a.faces, b.faces)


@pytest.mark.parametrize("level", [0, 1, 2])
def test_bricks_run_serially_give_the_mesh_of_one_run(level):
    path = os.path.join(MODELS, "rocket.stl")
    one = octomesh.mesh(*octomesh.read(path), resolution=40)
    plan = od.plan(path, bricks=level, resolution=40)
    assert 1 <= len(plan.bricks) <= 8 ** level
    parts = [od.brick(plan, i) for i in range(len(plan.bricks))]
    same(one, od.stitch(plan, parts[::-1]))
    with pytest.raises(octomesh.InputError, match="missing"):
        od.stitch(plan, parts[1:])


def test_bricks_on_a_local_cluster_of_two_processes():
    distributed = pytest.importorskip("distributed")
    # A thin-walled box (walls a quarter of a cell) and the bracket, as arrays sent to the
    # workers and as a path they read.
    v, f = box((0, 0, 0), (1, 1, 1))
    w = 0.25 / 24
    iv, if_ = box((w, w, w), (1 - w, 1 - w, 1 - w))
    thin = (np.vstack([v, iv]), np.vstack([f, if_[:, ::-1] + len(v)]))
    bracket = os.path.join(MODELS, "bracket.stl")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        for source, n in ((thin, 24), (bracket, 48)):
            arrays = source if isinstance(source, tuple) else octomesh.read(source)
            one = octomesh.mesh(*arrays, resolution=n)
            for level in (1, 2):
                plan = od.plan(source, bricks=level, resolution=n)
                same(one, od.run(plan, client))
        # A brick that cannot run (a plan of another level's codes) raises here.
        plan = od.plan(bracket, bricks=1, resolution=48)
        bad = dataclasses.replace(plan, bricks=plan.bricks + (1 << 20,))
        with pytest.raises(octomesh.OptionsError):
            od.run(bad, client)


def test_plans_the_bricks_cannot_build_are_refused():
    path = os.path.join(MODELS, "bracket.stl")
    with pytest.raises(octomesh.OptionsError, match="top-down"):
        od.plan(path, bricks=1, resolution=32, method="dmc", build="bottom-up")
    with pytest.raises(octomesh.OptionsError, match="level"):
        od.plan(path, bricks=9, resolution=32)
    with pytest.raises(TypeError):
        od.plan(path, bricks=1, resolutoin=32)
