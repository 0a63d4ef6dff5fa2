#!/usr/bin/env python3
"""Writes the hostile input files of issue 8 into this folder, and expected.json: for each
file, the exit code of `octomesh mesh FILE -o OUT` and a part of its message (the file's
name and the place, then what is wrong). They are also the fuzzers' seeds. Run it again
after changing a case; the files are committed."""
import json, os, struct

here = os.path.dirname(os.path.abspath(__file__))
cases = {}

def put(name, data, code, message=""):
    with open(os.path.join(here, name), "wb") as f:
        f.write(data if isinstance(data, bytes) else data.encode())
    cases[name] = {"exit": code, "message": message}

tetra = [((0, 0, 0), (0, 1, 0), (1, 0, 0)), ((0, 0, 0), (1, 0, 0), (0, 0, 1)),
         ((0, 0, 0), (0, 0, 1), (0, 1, 0)), ((1, 0, 0), (0, 1, 0), (0, 0, 1))]

def ascii_stl(tris, name="t"):
    s = "solid %s\n" % name
    for t in tris:
        s += " facet normal 0 0 0\n  outer loop\n"
        for v in t:
            s += "   vertex %s %s %s\n" % v
        s += "  endloop\n endfacet\n"
    return s + "endsolid %s\n" % name

def binary_stl(header, tris, declared=None):
    b = header.encode().ljust(80, b"\0")[:80]
    b += struct.pack("<I", len(tris) if declared is None else declared)
    for t in tris:
        b += struct.pack("<3f", 0, 0, 0) + b"".join(struct.pack("<3f", *v) for v in t) + b"\0\0"
    return b

# STL
put("empty.stl", b"", 2, "empty.stl: file is empty")
put("solid_only.stl", "solid x\nendsolid x\n", 2, "solid_only.stl: the file holds no triangles")
put("binary_solid_header.stl", binary_stl("solid but binary", tetra), 0)
put("truncated.stl", binary_stl("binary", tetra)[:-20], 2, "truncated.stl: truncated or corrupt binary STL")
put("four_vertices.stl", ascii_stl(tetra).replace("   vertex 1 0 0\n  endloop", "   vertex 1 0 0\n   vertex 1 1 1\n  endloop", 1),
    2, "four_vertices.stl:7: facet has more than three vertices")
put("word.stl", ascii_stl(tetra).replace("vertex 0 1 0", "vertex 0 abc 0", 1), 2, "word.stl:5: expected a coordinate, found 'abc'")
put("big.stl", ascii_stl(tetra).replace("vertex 0 1 0", "vertex 0 1e300 0", 1), 2, "big.stl:5: coordinate '1e300' is out of range")
put("nan_binary.stl", binary_stl("b", [((0, 0, 0), (float("nan"), 1, 0), (1, 0, 0))] + tetra[1:]), 2, "nan_binary.stl: triangle 0: coordinate nan is not finite")
put("huge_count.stl", binary_stl("b", tetra, declared=2**31), 2, "huge_count.stl: truncated or corrupt binary STL: the header declares 2147483648 triangles")
put("ascii_truncated.stl", ascii_stl(tetra)[:200], 2, "ascii_truncated.stl:15: expected 'endfacet'")
# OBJ
cube_v = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 0 1\nv 1 1 1\nv 0 1 1\n"
cube_f = "f 1 4 3 2\nf 5 6 7 8\nf 1 2 6 5\nf 2 3 7 6\nf 3 4 8 7\nf 4 1 5 8\n"
put("cube.obj", cube_v + cube_f, 0)
put("range.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n", 2, "range.obj:4: vertex index 4 is out of range")
put("negative_index.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf -1 -2 -4\n", 2, "negative_index.obj:4: vertex index -4 refers before the first vertex")
put("word.obj", "v 0 0 0\nv 1 x 0\n", 2, "word.obj:2: expected a coordinate, found 'x'")
put("inf.obj", "v 0 0 0\nv 1 inf 0\nv 0 1 0\nf 1 2 3\n", 2, "inf.obj:2: coordinate 'inf' is not finite")
put("huge_index.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 99999999999999999999\n", 2, "huge_index.obj:4: expected a vertex index")
put("no_faces.obj", "v 0 0 0\nv 1 0 0\n", 2, "no_faces.obj: the file holds no triangles")
# OFF
put("negative_count.off", "OFF\n-4 1 0\n", 2, "negative_count.off:2: negative vertex or face count")
put("range.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 3\n", 2, "range.off:6: vertex index 3 is out of range")
put("nan.off", "OFF\n3 1 0\n0 0 0\n1 nan 0\n0 1 0\n3 0 1 2\n", 2, "nan.off:4: coordinate 'nan' is not finite")
put("huge_count.off", "OFF\n3 2147483647 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n", 2, "huge_count.off:2: the header declares 3 vertices and 2147483647 faces, more than a file")
put("short.off", "OFF\n3 2 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n", 2, "short.off:7: file ends after 1 of 2 faces")
put("header.off", "OFX\n3 1 0\n", 2, "header.off:1: expected the 'OFF' header")
put("face_size.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n-3 0 1 2\n", 2, "face_size.off:6: face with -3 vertices")

# PLY
def ply_header(fmt, nv, nf, vtype="float"):
    return ("ply\nformat %s 1.0\ncomment hostile\nelement vertex %d\nproperty %s x\nproperty %s y\nproperty %s z\n"
            "element face %d\nproperty list uchar int vertex_indices\nend_header\n" % (fmt, nv, vtype, vtype, vtype, nf))

def binary_ply(big, nv=4, faces=((0, 2, 1), (0, 1, 3), (0, 3, 2), (1, 2, 3)), declared_v=None):
    e = ">" if big else "<"
    b = ply_header("binary_big_endian" if big else "binary_little_endian", declared_v or nv, len(faces)).encode()
    xyz = [(0, 0, 0), (1, 0, 0), (0, 1, 0), (0, 0, 1)]  # a tetrahedron
    for v in xyz[:nv]:
        b += struct.pack(e + "3f", *v)
    for f in faces:
        b += struct.pack(e + "B", len(f)) + b"".join(struct.pack(e + "i", i) for i in f)
    return b

put("big_endian.ply", binary_ply(True), 0)
put("little_endian.ply", binary_ply(False), 0)
put("count.ply", ply_header("ascii", 4, 2) + "0 0 0\n1 0 0\n1 1 0\n0 1 1\n3 0 1 2\n", 2, "count.ply:16: file ends inside face 1")
put("type.ply", ply_header("ascii", 3, 1, "float128"), 2, "type.ply:5: unknown property type 'float128'")
put("huge_count.ply", binary_ply(False, declared_v=2**31 - 1), 2, "huge_count.ply:4: element 'vertex' declares 2147483647 items, more than the remaining")
put("cut.ply", binary_ply(True)[:-6], 2, "cut.ply: binary PLY ends inside face")
put("range.ply", ply_header("ascii", 3, 1) + "0 0 0\n1 0 0\n1 1 0\n3 0 1 7\n", 2, "range.ply:14: face 0: vertex index 7 is out of range")
put("format.ply", "ply\nformat binary_middle_endian 1.0\nend_header\n", 2, "format.ply:2: unknown PLY format")
put("no_header_end.ply", "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\n", 2, "no_header_end.ply:5: file ends inside the header")

with open(os.path.join(here, "expected.json"), "w") as f:
    json.dump(cases, f, indent=1, sort_keys=True)
    f.write("\n")
