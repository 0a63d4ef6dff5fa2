"""The Python package: in-memory meshing equals the command line, arrays are checked,
progress and cancel, threads, files round-trip through meshio."""
import json
import os
import signal
import subprocess
import threading
import time

import numpy as np
import pytest

import octomesh
from conftest import MODELS, box, run_cli


def test_mesh_in_memory_equals_the_command_line(bracket, tmp_path):
    out = tmp_path / "b.ply"  # PLY holds doubles: the bytes of the positions survive
    r = run_cli("mesh", os.path.join(MODELS, "bracket.stl"), "-o", out, "--resolution", 96, "-q")
    assert r.returncode == 0, r.stderr
    v_cli, f_cli = octomesh.read(str(out))
    result = octomesh.mesh(*bracket, resolution=96)
    assert np.array_equal(result.vertices, v_cli)
    assert np.array_equal(result.faces, f_cli)
    assert result.stats["output"]["triangles"] == len(f_cli)
    assert result.vertices.dtype == np.float64 and result.faces.dtype == np.int64
    assert result.vertices.shape[1] == 3 and result.faces.shape[1] == 3


def test_results_are_read_only(bracket):
    result = octomesh.mesh(*bracket, resolution=32)
    with pytest.raises(ValueError):
        result.vertices[0, 0] = 1.0
    with pytest.raises(ValueError):
        result.faces[0, 0] = 0


def test_any_array_like_is_accepted():
    v, f = box((0, 0, 0), (1, 1, 1))
    from_lists = octomesh.mesh(v.tolist(), f.tolist(), resolution=16)
    from_int32 = octomesh.mesh(v.astype(np.float32), f.astype(np.int32), resolution=16)
    assert len(from_lists.faces) == 12  # a box: one vertex per corner, 12 triangles
    assert np.array_equal(from_lists.faces, from_int32.faces)
    # Exact corners: the box's vertices are the output's.
    # Each corner of the box within 1e-12 of an output vertex (the top-down build fits the
    # planes of the input's pieces, whose centroids carry rounding of 1e-16).
    got = np.asarray(from_lists.vertices)
    assert all(np.min(np.abs(got - corner).max(axis=1)) <= 1e-12 for corner in np.asarray(v, dtype=float))


@pytest.mark.parametrize("vertices, faces, argument, words", [
    (np.zeros((4, 2)), [[0, 1, 2]], "vertices", "shape (n, 3)"),
    ([[0, 0, 0], [1, 0, 0], [np.nan, 1, 0]], [[0, 1, 2]], "vertices", "non-finite"),
    ([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 3]], "faces", "out of range"),
    ([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, -1]], "faces", "out of range"),
    ([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0.0, 1.0, 2.0]], "faces", "integer"),
    ([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1]], "faces", "shape (m, 3)"),
    ("not numbers", [[0, 1, 2]], "vertices", ""),
])
def test_bad_arrays_raise_value_error_naming_the_argument(vertices, faces, argument, words):
    with pytest.raises(ValueError) as e:
        octomesh.mesh(vertices, faces)
    assert str(e.value).startswith(argument + ":"), str(e.value)
    assert words in str(e.value)


def test_invalid_input_and_options():
    v, f = box((0, 0, 0), (1, 1, 1))
    with pytest.raises(octomesh.InputError, match="encloses no solid"):
        octomesh.mesh([[0, 0, 0], [1, 0, 0], [1, 1, 0]], [[0, 1, 2]])  # a sheet bounds nothing
    with pytest.raises(octomesh.InputError, match="no triangles"):
        octomesh.mesh(np.zeros((0, 3)), np.zeros((0, 3), dtype=int))
    with pytest.raises(ValueError, match="--error"):
        octomesh.mesh(v, f, error=float("nan"))
    with pytest.raises(octomesh.OptionsError, match="--resolution"):
        octomesh.mesh(v, f, resolution=0)
    with pytest.raises(ValueError, match="method"):
        octomesh.mesh(v, f, method="quads")
    with pytest.raises(TypeError):
        octomesh.mesh(v, f, resolutoin=32)  # a misspelt keyword


def test_progress_is_called_from_the_calling_thread(bracket):
    events, threads = [], set()

    def progress(stage, done, total):
        events.append((stage, done, total))
        threads.add(threading.get_ident())

    octomesh.mesh(*bracket, resolution=48, progress=progress)
    assert threads == {threading.get_ident()}
    stages = [s for s, _, _ in events]
    for stage in ("prepare", "bvh", "octree", "contour"):  # top-down: no sampling stage of its own
        assert stage in stages
        assert (stage, 0) in [(s, d) for s, d, _ in events]  # each stage starts at 0
        ends = [(d, t) for s, d, t in events if s == stage]
        assert ends[-1][0] == ends[-1][1]  # ... and ends at its total
    assert all(0 <= d <= t for _, d, t in events)


def test_returning_false_cancels(bracket):
    seen = []

    def stop_in_octree(stage, done, total):
        seen.append(stage)
        return stage != "octree"

    with pytest.raises(octomesh.Cancelled):
        octomesh.mesh(*bracket, resolution=96, progress=stop_in_octree)
    assert seen[-1] == "octree"  # nothing after the stage that said stop
    # The package is usable again after a cancel.
    assert len(octomesh.mesh(*bracket, resolution=32).faces) > 0


def test_an_exception_in_the_callback_reaches_the_caller(bracket):
    def fail(stage, done, total):
        raise RuntimeError("from the callback")

    with pytest.raises(RuntimeError, match="from the callback"):
        octomesh.mesh(*bracket, resolution=32, progress=fail)


def test_two_threads_get_the_results_of_one_after_the_other(bracket):
    v, f = octomesh.read(os.path.join(MODELS, "rocket.stl"))
    one = octomesh.mesh(*bracket, resolution=80)
    two = octomesh.mesh(v, f, resolution=80)
    results = {}

    def run(name, args):
        results[name] = octomesh.mesh(*args, resolution=80)

    ta = threading.Thread(target=run, args=("bracket", bracket))
    tb = threading.Thread(target=run, args=("rocket", (v, f)))
    ta.start(), tb.start()
    ta.join(), tb.join()
    assert np.array_equal(results["bracket"].vertices, one.vertices)
    assert np.array_equal(results["bracket"].faces, one.faces)
    assert np.array_equal(results["rocket"].vertices, two.vertices)
    assert np.array_equal(results["rocket"].faces, two.faces)


def test_check_reports_topology_and_distances(bracket):
    result = octomesh.mesh(*bracket, resolution=64)
    cell = result.stats["grid"]["cell"]
    report = octomesh.check(result.vertices, result.faces, ref=bracket, cell=cell)
    m = report["mesh"]
    assert m["closed"] and m["manifold"] and m["oriented"]
    assert m["self_intersecting_pairs"] == 0
    assert m["euler"] == -4  # the bracket's genus 3
    assert report["distance"]["hausdorff"]["cells"] <= 1.0
    # Two cubes sharing an edge through vertices of their own: non-manifold once welded.
    a, fa = box((0, 0, 0), (1, 1, 1))
    b, fb = box((1, 1, 0), (2, 2, 1))
    two = octomesh.check(np.vstack([a, b]), np.vstack([fa, fb + 8]))["mesh"]
    assert two["welded_vertices"] == 2 and two["nonmanifold_edges"] == 1 and not two["manifold"]


def test_tolerance_in_cells_or_absolute_matches_the_command_line(bracket, tmp_path):
    out = tmp_path / "t.ply"
    r = run_cli("mesh", os.path.join(MODELS, "bracket.stl"), "-o", out, "--resolution", 64, "--tolerance", 2, "-q")
    assert r.returncode == 0, r.stderr
    v_cli, f_cli = octomesh.read(str(out))
    coarse = octomesh.mesh(*bracket, resolution=64, tolerance=2)
    assert np.array_equal(coarse.faces, f_cli) and np.array_equal(coarse.vertices, v_cli)
    assert coarse.stats["octree"]["tolerance_cells"] == 2
    cell = coarse.stats["grid"]["cell"]
    same = octomesh.mesh(*bracket, resolution=64, tolerance_absolute=2 * cell)
    assert same.stats["octree"]["tolerance_cells"] == pytest.approx(2)
    fine = octomesh.mesh(*bracket, resolution=64)
    assert len(fine.faces) > len(coarse.faces)
    report = octomesh.check(coarse.vertices, coarse.faces, ref=bracket, cell=cell)
    assert report["mesh"]["closed"] and report["mesh"]["manifold"]
    assert report["distance"]["hausdorff"]["cells"] <= 2.0
    bad = run_cli("mesh", os.path.join(MODELS, "bracket.stl"), "-o", tmp_path / "x.ply", "--tolerance", "2xyz")
    assert bad.returncode != 0 and "--tolerance" in bad.stderr and not (tmp_path / "x.ply").exists()


def test_open_input_is_patched_unless_asked_not_to(tmp_path):
    v, f = box((0.013, -0.21, 0.37), (1.029, 0.61, 1.11))
    open_box = (v, f[2:])  # one face missing
    path = tmp_path / "open.obj"
    octomesh.write(str(path), *open_box)
    out = tmp_path / "o.ply"
    r = run_cli("mesh", path, "-o", out, "--resolution", 24, "-q")
    assert r.returncode == 0, r.stderr
    v_cli, f_cli = octomesh.read(str(out))
    patched = octomesh.mesh(*open_box, resolution=24)
    assert np.array_equal(patched.faces, f_cli) and np.array_equal(patched.vertices, v_cli)
    assert patched.stats["input"]["holes"]["filled"] == 1
    assert patched.stats["octree"]["build"]["method"] == "top-down"
    left = octomesh.mesh(*open_box, resolution=24, fill_holes=False)
    assert left.stats["input"]["holes"]["filled"] == 0
    assert left.stats["octree"]["build"]["method"] == "bottom-up"
    for m in (patched, left):
        report = octomesh.check(m.vertices, m.faces)
        assert report["mesh"]["closed"] and report["mesh"]["manifold"]


def test_read_write_round_trip_with_meshio(bracket, tmp_path):
    meshio = pytest.importorskip("meshio")
    result = octomesh.mesh(*bracket, resolution=48)
    for ext in ("obj", "off", "ply"):
        path = tmp_path / ("out." + ext)
        octomesh.write(str(path), result.vertices, result.faces)
        m = meshio.read(str(path))
        assert np.allclose(m.points, result.vertices, rtol=0, atol=1e-12), ext
        assert np.array_equal(m.cells_dict["triangle"], result.faces), ext
    # A mesh meshio wrote, read by octomesh: the input model (the reader drops zero-area
    # faces, which the top-down build's output can still hold on creases: issue 18).
    path = tmp_path / "from_meshio.obj"
    meshio.write_points_cells(str(path), bracket[0], [("triangle", bracket[1])])
    v, f = octomesh.read(str(path))
    assert np.allclose(v, bracket[0], rtol=0, atol=1e-9)
    assert np.array_equal(f, bracket[1])


def test_read_names_the_file_and_line(tmp_path):
    bad = tmp_path / "bad.obj"
    bad.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n")
    with pytest.raises(octomesh.InputError, match=r"bad\.obj:4"):
        octomesh.read(str(bad))
    with pytest.raises(octomesh.InputError, match="missing"):
        octomesh.read(str(tmp_path / "missing.stl"))


def test_level_set_writes_a_vdb_the_command_line_meshes_back(tmp_path):
    v, f = octomesh.read(os.path.join(MODELS, "sphere.stl"))
    path = tmp_path / "s.vdb"
    stats = octomesh.level_set(v, f, path, resolution=32)
    assert stats["level_set"]["active_voxels"] > 1000
    assert path.exists()
    r = run_cli("mesh", path, "-o", tmp_path / "back.obj", "--check", "--require", "closed,manifold", "-q")
    assert r.returncode == 0, r.stderr


def test_keyboard_interrupt_stops_a_run(bracket):
    """Ctrl-C (SIGINT to the process) raises KeyboardInterrupt in the meshing thread."""
    timer = threading.Timer(0.3, lambda: os.kill(os.getpid(), signal.SIGINT))
    start = time.monotonic()
    timer.start()
    with pytest.raises(KeyboardInterrupt):
        # DMC at 512: about 3.5 s (DC at 4096 now takes 0.3 s, as long as the timer)
        octomesh.mesh(*bracket, resolution=512, method="dmc")
    elapsed = time.monotonic() - start
    timer.join()
    assert elapsed < 0.3 + 2.0, elapsed  # measured: about 0.1 s after the signal
    assert len(octomesh.mesh(*bracket, resolution=32).faces) > 0  # usable afterwards


def test_ctrl_c_stops_the_command_line_without_output(tmp_path):
    """SIGINT during the octree: exit 130, a message, no output file, no temporary left."""
    from conftest import BINARY
    if not BINARY:
        pytest.skip("OCTOMESH_BINARY is not set (run through ctest)")
    out = tmp_path / "b.ply"
    # DMC at 512: seconds in the octree's rounds (DC at 4096 is done in 0.3 s, before the signal)
    p = subprocess.Popen([BINARY, "mesh", os.path.join(MODELS, "bracket.stl"), "-o", str(out), "--resolution",
                          "512", "--method", "dmc", "--progress", "json"], stderr=subprocess.PIPE, text=True)
    events = []
    for line in p.stderr:
        events.append(json.loads(line))
        if events[-1]["stage"] == "octree":
            break
    sent = time.monotonic()
    p.send_signal(signal.SIGINT)
    rest = p.stderr.read()
    code = p.wait()
    elapsed = time.monotonic() - sent
    assert code == 130, rest
    assert "interrupted" in rest or "cancelled" in rest, rest
    assert elapsed < 2.0, elapsed  # measured: well under a second
    assert list(tmp_path.iterdir()) == []
    assert {"stage", "done", "total", "seconds"} <= set(events[0])


def test_mesh_cad_tags_every_triangle_with_its_face_as_the_command_line_writes(tmp_path):
    import octomesh
    if not octomesh.cad_available:
        pytest.skip("this build has no CAD input (OpenCASCADE)")
    part = os.path.join(os.path.dirname(__file__), "..", "..", ".cache", "occt-data", "occ", "solid.brep")
    if not os.path.exists(part):
        pytest.skip(part + " is missing: run scripts/fetch-occt-data")
    r = octomesh.mesh_cad(part, resolution=64)
    assert r.source_face.shape == (len(r.faces),) and r.source_body.shape == (len(r.faces),)
    assert (r.source_face >= 0).all() and (r.source_body == 0).all()
    faces = r.stats["sources"]["faces"]
    assert len(faces) == r.stats["input"]["cad"]["faces"] == 8
    assert [f["output_triangles"] for f in faces] == np.bincount(r.source_face, minlength=8).tolist()
    report = octomesh.check(r.vertices, r.faces)
    assert report["mesh"]["closed"] and report["mesh"]["manifold"]
    out = tmp_path / "solid.ply"
    assert run_cli("mesh", part, "-o", out, "--resolution", 64, "-q").returncode == 0
    v, f = octomesh.read(str(out))
    np.testing.assert_array_equal(v, r.vertices)
    np.testing.assert_array_equal(f, r.faces)
    with pytest.raises(TypeError):
        octomesh.mesh_cad(part, resolutoin=64)
    with pytest.raises(octomesh.InputError, match="nothing.step"):
        octomesh.mesh_cad(tmp_path / "nothing.step")


def test_sources_tag_each_output_triangle_with_an_input_triangle(bracket):
    import octomesh
    v, f = bracket
    r = octomesh.mesh(v, f, resolution=32, sources=True)
    assert r.source_triangle.shape == (len(r.faces),)
    assert (r.source_triangle >= 0).all() and (r.source_triangle < len(f)).all()
    assert octomesh.mesh(v, f, resolution=32).source_triangle is None
    # A box without its x = 0 face: the patch that closes it is no input triangle (-1).
    bv, bf = box((0, 0, 0), (1, 1, 1))
    r = octomesh.mesh(bv, bf[2:], resolution=16, sources=True)
    centroids = r.vertices[r.faces].mean(axis=1)
    on_patch = np.abs(centroids[:, 0]) < 1e-12
    assert on_patch.any() and (r.source_triangle[on_patch] == -1).all()
    assert (r.source_triangle[~on_patch] >= 0).all() and (r.source_triangle < len(bf) - 2).all()
    assert r.stats["sources"]["untagged"] == int(on_patch.sum())


def test_offset_of_an_open_sheet_is_a_closed_solid_about_it():
    # A square sheet bounds no solid; its offset at two cells is a rounded slab about it.
    vertices = [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]]
    faces = [[0, 1, 2], [0, 2, 3]]
    with pytest.raises(octomesh.InputError, match="open sheets"):
        octomesh.mesh(vertices, faces, resolution=16)
    r = octomesh.mesh(vertices, faces, resolution=16, offset=2, check=True)
    assert r.stats["offset"]["distance_cells"] == pytest.approx(2)
    mesh = r.stats["check"]["mesh"]
    assert mesh["closed"] and mesh["manifold"] and mesh["components"] == 1
    assert mesh["self_intersecting_pairs"] == 0
    h = 1 / 16
    v = np.asarray(r.vertices)
    nearest = np.stack([np.clip(v[:, 0], 0, 1), np.clip(v[:, 1], 0, 1), np.zeros(len(v))], axis=1)
    assert np.all(np.abs(np.linalg.norm(v - nearest, axis=1) - 2 * h) <= h)


def test_a_plate_thinner_than_the_finest_cell_is_meshed_thickened_unless_asked_not_to():
    # A plate a fortieth of a cell thick at N = 16 (the finest cell is a sixteenth), turned
    # so that no face lies along a grid plane.
    flat, f = box((0, 0, 0), (1, 0.6, 0.025 / 16))
    c, s = np.cos(0.4), np.sin(0.4)
    turn = np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]) @ np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    v = flat @ turn.T
    r = octomesh.mesh(v, f, resolution=16, check=True)
    assert r.stats["thickening"]["distance_cells"] == pytest.approx(0.5)
    assert r.stats["thickening"]["triangles"] == 12
    mesh = r.stats["check"]["mesh"]
    assert mesh["closed"] and mesh["manifold"] and mesh["components"] == 1
    assert mesh["self_intersecting_pairs"] == 0
    # Every output vertex within a cell of the plate, and about half a cell off it.
    h = (v.max(axis=0) - v.min(axis=0)).max() / 16
    out = np.asarray(r.vertices) @ turn  # back into the plate's frame
    nearest = np.stack([np.clip(out[:, 0], 0, 1), np.clip(out[:, 1], 0, 0.6),
                        np.clip(out[:, 2], 0, 0.025 / 16)], axis=1)
    d = np.linalg.norm(out - nearest, axis=1)
    assert d.max() <= h and d.max() >= 0.4 * h
    as_it_comes = octomesh.mesh(v, f, resolution=16, thicken=False)
    assert "thickening" not in as_it_comes.stats


def test_a_slot_thinner_than_the_finest_cell_is_meshed_widened():
    # The block [0, 1]^3 with a slot a tenth of a cell wide at N = 64: x from a to a + w,
    # every y, z from 0.3 to the top (a prism over its profile in xz).
    a, w, b = 0.4537, 0.1 / 64, 0.3
    profile = [(0, 0), (1, 0), (1, 1), (a + w, 1), (a + w, b), (a, b), (a, 1), (0, 1)]
    v = np.array([(x, y, z) for y in (0.0, 1.0) for x, z in profile])
    f = []
    for i in range(8):
        j = (i + 1) % 8
        f += [(i, 8 + j, j), (i, 8 + i, 8 + j)]
    for p, q, t in [(0, 1, 4), (0, 4, 5), (1, 2, 3), (1, 3, 4), (0, 5, 6), (0, 6, 7)]:
        f += [(p, q, t), (8 + p, 8 + t, 8 + q)]
    r = octomesh.mesh(v, np.array(f), resolution=64, check=True)
    gaps = r.stats["thickening"]["gaps"]
    assert r.stats["thickening"]["triangles"] == 0 and 4 <= gaps["triangles"] <= 6
    mesh = r.stats["check"]["mesh"]
    assert mesh["closed"] and mesh["manifold"] and mesh["components"] == 1
    assert mesh["self_intersecting_pairs"] == 0
    # Open: no output vertex within half a cell (less the contouring's slack) of the slot's
    # mid-plane below its mouth and above its bottom, and some beside it.
    out = np.asarray(r.vertices)
    inside = (out[:, 2] > b + 2 / 64) & (out[:, 2] < 1 - 2 / 64)
    dx = np.abs(out[inside, 0] - (a + w / 2))
    assert dx.min() >= 0.25 / 64 and np.count_nonzero(dx < 1 / 64) > 0
    assert "thickening" not in octomesh.mesh(v, np.array(f), resolution=64, thicken=False).stats


def test_inward_offset_of_a_cube_is_the_smaller_cube():
    # The inner offset keeps the points farther than D from the surface: a cube's is the
    # cube shrunk by D on every side, its edges and corners sharp.
    v = np.array([[x, y, z] for z in (0, 1) for y in (0, 1) for x in (0, 1)], dtype=float)
    f = np.array([[0, 2, 3], [0, 3, 1], [4, 5, 7], [4, 7, 6], [0, 1, 5], [0, 5, 4],
                  [1, 3, 7], [1, 7, 5], [3, 2, 6], [3, 6, 7], [2, 0, 4], [2, 4, 6]])
    r = octomesh.mesh(v, f, resolution=16, offset_absolute=0.1, inward=True, check=True)
    assert r.stats["offset"]["inward"]
    mesh = r.stats["check"]["mesh"]
    assert mesh["closed"] and mesh["manifold"] and mesh["components"] == 1
    out = np.asarray(r.vertices)
    inside = np.minimum(out.min(axis=1), 1 - out.max(axis=1))
    assert np.allclose(inside, 0.1, atol=1e-9)
    with pytest.raises(octomesh.OptionsError):
        octomesh.mesh(v, f, resolution=16, inward=True)


def test_dmc_on_the_top_down_octree_equals_the_command_line(bracket, tmp_path):
    # DMC's octree built top-down, without a cap on the leaves: the same mesh as the
    # command line's, and a closed 2-manifold of the bracket's genus within a cell.
    options = dict(resolution=64, method="dmc", build="top-down", max_leaf=0)
    r = octomesh.mesh(*bracket, **options)
    assert r.stats["octree"]["build"]["method"] == "top-down"
    out, mine = tmp_path / "b.ply", tmp_path / "mine.ply"
    cli = run_cli("mesh", os.path.join(MODELS, "bracket.stl"), "-o", out, "--resolution", 64, "--method", "dmc",
                  "--build", "top-down", "--max-leaf", 0, "-q")
    assert cli.returncode == 0, cli.stderr
    # The files, not read back: reading drops near-degenerate slivers (DMC's smallest
    # angles are near 0), which would renumber the faces.
    octomesh.write(str(mine), r.vertices, r.faces)
    assert out.read_bytes() == mine.read_bytes()
    cell = r.stats["grid"]["cell"]
    m = octomesh.check(r.vertices, r.faces, ref=bracket, cell=cell)
    assert m["mesh"]["closed"] and m["mesh"]["manifold"] and m["mesh"]["self_intersecting_pairs"] == 0
    assert m["mesh"]["euler"] == -4
    assert m["distance"]["hausdorff"]["cells"] < 1.0
