"""Runs in bricks on Dask: the top-down octree's build spread over worker processes.

    import octomesh, octomesh.distributed as od
    from distributed import Client, LocalCluster
    plan = od.plan("part.stl", bricks=2, resolution=1024)   # or od.plan((vertices, faces), ...)
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True) as cluster, Client(cluster) as client:
        result = od.run(plan, client)                        # an octomesh.Result

The result is the one octomesh.mesh() returns for the same input and options, to the
byte: each brick builds the octree under one node of level `bricks` (0 to 3) in a worker,
and the stitch (here, in this process) joins the parts and contours once ("Runs in
bricks" in the README). The plan holds the input as the run samples it (cleaned,
oriented, its holes closed; bytes), sent once to every worker; each brick keeps its share
of it. The stitch takes the prepared input for the input where it is the input itself
(no patch closed a hole, no open sheet was left out, no sources asked for); otherwise it
reads the input again (the file the plan names, or its arrays).
"""

import contextlib
import ctypes
import dataclasses
import os
from dataclasses import dataclass, field

import numpy as np

from . import _octomesh
from . import _MESH_OPTIONS, read

__all__ = ["Plan", "plan", "brick", "stitch", "run"]


@dataclass(frozen=True)
class Plan:
    """What every step of a run in bricks shares: the input (a path, or vertices and
    faces), the mesh options (mesh()'s keywords, defaults filled in), the octree level of
    the bricks, the bricks' codes there, and the input as the bricks read it (prepared)."""
    input: object
    options: dict
    level: int
    bricks: tuple = field(default=())
    prepared: bytes = field(default=b"", repr=False)


def _options(options):
    unknown = set(options) - set(_MESH_OPTIONS)
    if unknown:
        raise TypeError("unexpected keyword arguments: " + ", ".join(sorted(unknown)))
    kw = dict(_MESH_OPTIONS)
    kw.update(options)
    if any(options.get(k) is not None for k in ("voxel_size", "mesh_lines", "max_depth")):
        kw["resolution"] = None
    return kw


def _arrays(source):
    if isinstance(source, tuple):
        return source
    return read(str(source))


def plan(source, *, bricks=1, **options):
    """The bricks of a run: `source` is a mesh file's path or (vertices, faces); bricks
    the octree level (at most 8**bricks bricks: the nodes there that hold input); the other
    keywords are octomesh.mesh()'s. Raises OptionsError for runs that do not build their
    octree top-down (dmc, uniform, mesh lines, offsets, open input left to the bottom-up
    build) and for a level out of range."""
    kw = _options(options)
    if not isinstance(source, tuple):
        source = str(source)
    else:
        source = (np.ascontiguousarray(source[0], dtype=np.float64), np.ascontiguousarray(source[1], dtype=np.int64))
    v, f = _arrays(source)
    codes, prepared = _octomesh._plan_bricks(v, f, kw, int(bricks))
    return Plan(source, kw, int(bricks), tuple(int(c) for c in codes), prepared)


# glibc's mallopt parameters (malloc.h).
_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3


@contextlib.contextmanager
def _malloc_for_a_brick():
    """Dask's nanny starts its workers with MALLOC_TRIM_THRESHOLD_=65536 (so that they give
    memory back to the system). Set so, glibc also stops raising its mmap threshold: every
    block over 128 KiB is then mapped and unmapped afresh, and a brick's arrays fault their
    pages in again and again (the 1.3M-triangle fandisk's 39 bricks at 1024 took 10.9 s one
    after another with it, 3.7 s without). Within a brick the thresholds are raised; then
    they are put back as the worker had them and the heap is trimmed, as it asked."""
    trim = os.environ.get("MALLOC_TRIM_THRESHOLD_")
    libc = None
    if trim is not None and trim.isdigit():
        try:
            libc = ctypes.CDLL("libc.so.6")
        except OSError:
            pass
    if libc is None:
        yield
        return
    libc.mallopt(_M_MMAP_THRESHOLD, 32 << 20)  # glibc's largest on 64-bit systems
    libc.mallopt(_M_TRIM_THRESHOLD, 256 << 20)
    try:
        yield
    finally:
        libc.mallopt(_M_MMAP_THRESHOLD, 128 << 10)  # glibc's default, which the variable fixes
        libc.mallopt(_M_TRIM_THRESHOLD, int(trim))
        libc.malloc_trim(0)


def brick(plan, index, threads=1):
    """One brick's part (bytes): the octree under plan.bricks[index], built here with
    `threads` worker threads (the part is the same for any count), from its share of
    plan.prepared (the input is not read)."""
    kw = dict(plan.options, threads=threads)
    with _malloc_for_a_brick():
        return _octomesh._mesh_brick(plan.prepared, kw, plan.level, plan.bricks[index])


def stitch(plan, parts, progress=None):
    """The Result of octomesh.mesh() for the plan's input and options, from every
    brick's part (any order). Raises InputError when a part is missing, repeated or of
    another run."""
    if plan.prepared:
        result = _octomesh._stitch_bricks_prepared(plan.prepared, plan.options, plan.level, list(parts), progress)
        if result is not None:
            return result
    v, f = _arrays(plan.input)
    return _octomesh._stitch_bricks(v, f, plan.options, plan.level, list(parts), progress)


def run(plan, client, threads_per_brick=1, progress=None):
    """Runs every brick of the plan on a Dask distributed Client (each brick a task in a
    worker, `threads_per_brick` threads each), then the stitch in this process; returns
    the Result. A brick that fails raises its error here, after the other bricks."""
    # The bricks need the prepared input, not the input: sent once to every worker.
    shared = client.scatter(dataclasses.replace(plan, input=None), broadcast=True)
    futures = [client.submit(brick, shared, i, threads_per_brick, pure=False) for i in range(len(plan.bricks))]
    parts = client.gather(futures)
    return stitch(plan, parts, progress)
