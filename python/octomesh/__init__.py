"""octomesh: watertight, sharp surface meshes from triangle-mesh CAD models.

    import octomesh
    vertices, faces = octomesh.read("part.stl")
    result = octomesh.mesh(vertices, faces, resolution=256)
    result.vertices, result.faces, result.stats["output"]["triangles"]
    octomesh.check(result.vertices, result.faces, ref=(vertices, faces))["mesh"]["manifold"]

Arrays: any array-like; vertices n x 3 (float64), faces m x 3 integer indices. Results are
read-only numpy arrays (vertices float64, faces int64). Keyword names are the command
line's long options (``--max-error`` is ``max_error``); ``None`` keeps the default.
Errors: ValueError for bad arrays (naming the argument), octomesh.InputError for input
that bounds no solid or has no valid triangle, octomesh.OptionsError (a ValueError) for
options out of range, octomesh.Cancelled when the progress callback returned False,
KeyboardInterrupt on Ctrl-C. The GIL is released while meshing.
"""

import inspect

from ._octomesh import (  # noqa: F401
    Cancelled,
    Error,
    InputError,
    OptionsError,
    ResourceError,
    Result,
    read,
    write,
)
from . import _octomesh

#: Whether this build reads STEP, IGES and BREP files (it was built with OpenCASCADE).
cad_available = _octomesh.cad_available

__all__ = ["mesh", "mesh_cad", "cad_available", "check", "read", "write", "level_set", "Result", "Error", "InputError", "OptionsError",
           "ResourceError", "Cancelled"]


def mesh(vertices, faces, *, resolution=256, voxel_size=None, mesh_lines=None, max_depth=None, method="dc",
         uniform=False, angle=None, error=None, min_depth=None, max_error=None, fix_intersections=None,
         near=None, snap=None, max_leaf=None, dmc_rounds=None, dmc_max_error=None, sign="auto",
         memory_limit=None, threads=None, eigen_threshold=None, check=False, lost_distance=None, build="auto",
         finest=None, tolerance=None, tolerance_absolute=None, fill_holes=None, thicken=None, keep_fragments=None,
         sources=False, offset=None, offset_absolute=None, inward=False, rounds="global", progress=None):
    """Meshes a triangle soup; returns a Result (vertices, faces, stats).

    resolution: cells along the longest side (or voxel_size: the cell size; or mesh_lines:
    {"x": [...], "y": [...], "z": [...]} plane coordinates). method: "dc" (adaptive dual
    contouring, sharp), "dmc" (dual marching cubes, keeps thin walls) or "mc". check: also
    check the output against the input (stats["check"]). stats["coverage"] counts the places
    where the input lies farther than lost_distance cells (default 1) from the output (parts
    thinner than a cell). build: "top-down" (the octree from the root, refined below the cell
    down to `finest` cells where parts are thinner), "bottom-up" (from every line of the
    uniform grid) or "auto" (top-down on closed input and on open input whose holes were
    patched, bottom-up on input left open). fill_holes (default True): patch each loop of
    boundary edges of open input from its own vertices before meshing (stats["input"]["holes"]);
    False leaves the holes to the winding number. thicken (default True): walls thinner
    than the finest cell the fine budget allows come out thickened to about a cell (within
    half a cell of the input; stats["thickening"]) instead of lost or in pieces, and gaps as thin
    (slots, cracks) widened to about a cell (stats["thickening"]["gaps"]) instead of filled.
    keep_fragments (default False): keep the output's fragments (components at most a cell
    wide, every vertex within the tolerance of the rest: tips of parts thinner than the
    finest cell, cut off) instead of leaving them out (stats["output"]["fragments_dropped"]).
    sources: also tag each output triangle
    with the input triangle it lies on (Result.source_triangle). tolerance
    (top-down): the Hausdorff distance the output may have, in cells (default 0.5), or
    tolerance_absolute in the model's units. offset: mesh the input's outer offset instead
    (every point within this many cells of its triangles; offset_absolute: in the model's
    units), for input that bounds no solid; with inward=True, a closed solid's inner offset
    (its points farther than the distance from its surface). rounds: "global" (the repair
    rounds on the whole tree) or "regions" (each octree region's first, then what crosses
    their boundaries; runs in bricks then do the first pass in the bricks). progress: a callable(stage, done,
    total) called from this thread; returning False cancels (octomesh.Cancelled). The other
    options are the command line's (``octomesh mesh --help``); memory_limit is in GB.
    """
    options = dict(resolution=resolution, voxel_size=voxel_size, mesh_lines=mesh_lines, max_depth=max_depth,
                   method=method, uniform=uniform, angle=angle, error=error, min_depth=min_depth,
                   max_error=max_error, fix_intersections=fix_intersections, near=near, snap=snap,
                   max_leaf=max_leaf, dmc_rounds=dmc_rounds, dmc_max_error=dmc_max_error, sign=sign,
                   memory_limit=memory_limit, threads=threads, eigen_threshold=eigen_threshold, check=check,
                   lost_distance=lost_distance, build=build, finest=finest, tolerance=tolerance,
                   tolerance_absolute=tolerance_absolute, fill_holes=fill_holes, thicken=thicken,
                   keep_fragments=keep_fragments, sources=sources, offset=offset,
                   offset_absolute=offset_absolute, inward=inward, rounds=rounds)
    if voxel_size is not None or mesh_lines is not None or max_depth is not None:
        options["resolution"] = None
    return _octomesh._mesh(vertices, faces, options, progress)


# mesh()'s options and their defaults, which mesh_cad() shares.
_MESH_OPTIONS = {name: p.default for name, p in inspect.signature(mesh).parameters.items()
                 if name not in ("vertices", "faces", "progress")}


def mesh_cad(path, *, deflection=None, deflection_absolute=None, cad_angle=None, progress=None, **options):
    """Meshes a CAD file (STEP, IGES or BREP, read with OpenCASCADE) as ``octomesh mesh
    part.step`` does; returns a Result whose source_face and source_body give each output
    triangle's B-rep face and body (stats["sources"]: triangles and area per face;
    stats["input"]["cad"]: format, unit, bodies, sewing). deflection: the tessellation's
    largest distance from the B-rep in cells (default 0.05), or deflection_absolute in the
    model's units; cad_angle in degrees (default 20). The other keywords are mesh()'s.
    Raises InputError naming the file when it cannot be read (or when this build has no
    CAD input: see cad_available)."""
    unknown = set(options) - set(_MESH_OPTIONS)
    if unknown:
        raise TypeError("mesh_cad() got unexpected keyword arguments: " + ", ".join(sorted(unknown)))
    kw = dict(_MESH_OPTIONS)
    kw.update(options, deflection=deflection, deflection_absolute=deflection_absolute, cad_angle=cad_angle)
    if any(options.get(k) is not None for k in ("voxel_size", "mesh_lines", "max_depth")):
        kw["resolution"] = None
    return _octomesh._mesh_cad(str(path), kw, progress)


def check(vertices, faces, ref=None, cell=None, *, accuracy=None, feature_angle=30.0, self_intersections=True):
    """The report of ``octomesh check --json`` as a dict: topology after welding vertices by
    position, self-intersecting pairs (exact predicates), angles and, with ref=(vertices,
    faces), distances to it (in cells too when cell is given)."""
    ref_vertices, ref_faces = (None, None) if ref is None else ref
    return _octomesh._check(vertices, faces, ref_vertices, ref_faces, float(cell or 0), float(accuracy or 0),
                            float(feature_angle), bool(self_intersections))


def level_set(vertices, faces, path, *, resolution=256, voxel_size=None, band=3.0, sign="auto", threads=None,
              memory_limit=None, progress=None):
    """Writes the input's narrow band of exact signed distances to an OpenVDB file (as
    ``octomesh vdb``); returns its statistics."""
    options = dict(resolution=None if voxel_size is not None else resolution, voxel_size=voxel_size, sign=sign,
                   threads=threads, memory_limit=memory_limit)
    return _octomesh._level_set(vertices, faces, str(path), options, float(band), progress)
