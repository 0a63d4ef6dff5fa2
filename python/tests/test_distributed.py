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
    stitched = od.stitch(plan, parts[::-1])
    same(one, stitched)
    # From the prepared input (closed: it is the input): the input's stats as one run's.
    assert stitched.stats["input"] == one.stats["input"]
    assert stitched.stats["coverage"] == one.stats["coverage"]
    # Without it, the stitch reads the input: the same.
    same(one, od.stitch(dataclasses.replace(plan, prepared=b""), parts))
    with pytest.raises(octomesh.InputError, match="missing"):
        od.stitch(plan, parts[1:])


def cube_on_brick_planes():
    """Two cubes fix the bounds ([0, 1]^3); a third has faces on the planes between bricks
    of level 2 and 3 at N = 32 (the pipeline's frame: 16 times finer than the cell,
    padding 16, the octree's root the next power of two of its cells), as in
    tests/test_bricks.cpp."""
    voxel, padding = 1.0 / 32 / 16, 16
    cells = int(np.ceil(1.0 / voxel - 1e-9)) + 2 * padding
    depth = int(np.ceil(np.log2(cells)))
    plane = lambda i: -padding * voxel + i * voxel  # noqa: E731
    quarter, eighth = plane(1 << (depth - 2)), plane(1 << (depth - 3))
    assert 0.35 < quarter < 0.6 and 0.05 < eighth < 0.3
    parts = [box((0, 0, 0), (0.3, 0.3, 0.3)), box((0.7, 0.7, 0.7), (1, 1, 1)),
             box((quarter, eighth, 0.4), (0.62, 0.6, 0.6))]
    v = np.vstack([p[0] for p in parts])
    f = np.vstack([p[1] + 8 * k for k, p in enumerate(parts)])
    return v, f


def test_bricks_on_a_local_cluster_of_two_processes():
    distributed = pytest.importorskip("distributed")
    # The six shapes, as arrays sent to the workers or as a path the plan reads: a
    # sphere, the bracket, fandisk (CGAL's, where scripts/test fetched it), a thin-walled
    # box (walls a quarter of a cell; and a tenth, which the stitch builds thickened), an
    # open part (a box without its top, its hole filled from its own vertices) and a cube
    # whose faces lie on the bricks' planes.
    v, f = box((0, 0, 0), (1, 1, 1))

    def walled(w):
        iv, if_ = box((w, w, w), (1 - w, 1 - w, 1 - w))
        return np.vstack([v, iv]), np.vstack([f, if_[:, ::-1] + len(v)])
    ov, of = box((0, 0, 0), (1, 0.7, 0.4))
    shapes = [(os.path.join(MODELS, "sphere.stl"), 32), (os.path.join(MODELS, "bracket.stl"), 48),
              (walled(0.25 / 24), 24), ((ov, of[:-2]), 32), (cube_on_brick_planes(), 32), (walled(0.1 / 16), 16)]
    fandisk = os.path.join(MODELS, "..", ".cache", "cgal-data", "meshes", "fandisk.off")
    if os.path.exists(fandisk):
        shapes.append((fandisk, 128))
    else:
        print(f"fandisk skipped: {fandisk} is missing (scripts/fetch-cgal-data fetches it)")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        for source, n in shapes:
            arrays = source if isinstance(source, tuple) else octomesh.read(source)
            one = octomesh.mesh(*arrays, resolution=n)
            if source is shapes[4][0]:
                assert one.stats["grid"]["min_spacing"] == 1.0 / 32 / 16, "the test's frame is the run's"
            if source is shapes[5][0]:
                assert "thickening" in one.stats, "walls a tenth of a cell are thickened"
            for level in (0, 1, 2):
                plan = od.plan(source, bricks=level, resolution=n)
                assert 1 <= len(plan.bricks) <= 8 ** level
                same(one, od.run(plan, client))
        bracket = os.path.join(MODELS, "bracket.stl")
        # The repair rounds in two passes: each region's in its brick, the rest in the stitch.
        one = octomesh.mesh(*octomesh.read(bracket), resolution=128, rounds="regions")
        assert one.stats["octree"]["refinement"]["passes"]["regions"]["first_intersecting_pairs"] > 0
        plan = od.plan(bracket, bricks=2, resolution=128, rounds="regions")
        stitched = od.run(plan, client)
        same(one, stitched)
        assert stitched.stats["octree"]["refinement"]["passes"] == one.stats["octree"]["refinement"]["passes"]
        with pytest.raises(ValueError):  # as for build=
            octomesh.mesh(*octomesh.read(bracket), resolution=48, rounds="everywhere")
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
