#include <algorithm>

#include "octomesh/sample.h"

namespace octomesh::detail {

int edge_corner(int edge, int end) {
  const int axis = edge / 4, t1 = edge & 1, t2 = (edge >> 1) & 1;
  return (t1 << ((axis + 1) % 3)) | (t2 << ((axis + 2) % 3)) | (end << axis);
}

namespace {

int edge_between(int c0, int c1) {
  const int diff = c0 ^ c1;
  const int axis = diff == 1 ? 0 : (diff == 2 ? 1 : 2);
  const int base = c0 & c1;
  const int t1 = (base >> ((axis + 1) % 3)) & 1, t2 = (base >> ((axis + 2) % 3)) & 1;
  return axis * 4 + t1 + 2 * t2;
}

McCase make_case(int signs, int join_inside) {
  auto in = [signs](int c) { return ((signs >> c) & 1) != 0; };
  // next[e]: the edge the contour reaches from edge e across one face.
  int next[12];
  std::fill(next, next + 12, -1);
  for (int axis = 0; axis < 3; ++axis)
    for (int side = 0; side < 2; ++side) {
      const int u = (axis + 1) % 3, v = (axis + 2) % 3;
      // Corners counter-clockwise seen from +axis; reversed for the face facing -axis,
      // so the order is counter-clockwise seen from outside the cube.
      int q[4] = {0, 1 << u, (1 << u) | (1 << v), 1 << v};
      for (int& c : q) c |= side << axis;
      if (side == 0) std::swap(q[1], q[3]);
      int edge[4];
      int kind[4];  // +1 entry (outside to inside), -1 exit, 0 none
      for (int m = 0; m < 4; ++m) {
        const int a = q[m], b = q[(m + 1) % 4];
        edge[m] = edge_between(a, b);
        kind[m] = in(a) == in(b) ? 0 : (in(b) ? 1 : -1);
      }
      // Each exit joins the entry just before it around the face: the inside region
      // that the exit leaves is closed off there, which separates the inside corners.
      // Joining the inside corners of an ambiguous face instead: each exit joins the entry
      // just after it (the same on faces with one entry).
      const bool join = (join_inside >> (2 * axis + side)) & 1;
      for (int m = 0; m < 4; ++m) {
        if (kind[m] != -1) continue;
        for (int step = 1; step < 4; ++step) {
          const int p = join ? (m + step) % 4 : (m + 4 - step) % 4;
          if (kind[p] == 1) {
            next[edge[m]] = edge[p];
            break;
          }
        }
      }
    }
  McCase result;
  result.polygon_of_edge.fill(-1);
  bool used[12] = {};
  for (int start = 0; start < 12; ++start) {
    if (next[start] < 0 || used[start]) continue;
    std::vector<std::uint8_t> loop;
    for (int e = start; !used[e]; e = next[e]) {
      used[e] = true;
      loop.push_back(static_cast<std::uint8_t>(e));
      result.polygon_of_edge[e] = static_cast<std::int8_t>(result.polygons.size());
    }
    // The loop runs counter-clockwise around the inside corners seen from outside the
    // cube, so its right-hand normal points into the solid: reverse it.
    std::reverse(loop.begin(), loop.end());
    result.polygons.push_back(std::move(loop));
  }
  return result;
}

}  // namespace

const std::array<McCase, 256>& mc_table() {
  static const std::array<McCase, 256> table = [] {
    std::array<McCase, 256> t;
    for (int s = 0; s < 256; ++s) t[s] = make_case(s, 0);
    return t;
  }();
  return table;
}

const McCase& mc_case(int signs, int join_inside) {
  static const std::vector<McCase> table = [] {
    std::vector<McCase> t(256 * 64);
    for (int s = 0; s < 256; ++s)
      for (int f = 0; f < 64; ++f) t[s * 64 + f] = make_case(s, f);
    return t;
  }();
  return table[signs * 64 + join_inside];
}

int ambiguous_faces(int signs) {
  int mask = 0;
  for (int axis = 0; axis < 3; ++axis)
    for (int side = 0; side < 2; ++side) {
      const int u = (axis + 1) % 3, v = (axis + 2) % 3;
      const int base = side << axis;
      const bool s00 = (signs >> base) & 1, s10 = (signs >> (base | 1 << u)) & 1;
      const bool s01 = (signs >> (base | 1 << v)) & 1, s11 = (signs >> (base | 1 << u | 1 << v)) & 1;
      if (s00 == s11 && s10 == s01 && s00 != s10) mask |= 1 << (2 * axis + side);
    }
  return mask;
}

bool one_polygon_through_face(int signs, int face) {
  const int axis = face / 2, side = face % 2;
  const McCase& mc = mc_table()[signs];
  int polygon = -1;
  for (int e = 0; e < 12; ++e) {
    const int c0 = edge_corner(e, 0), c1 = edge_corner(e, 1);
    if (((c0 >> axis) & 1) != side || ((c1 >> axis) & 1) != side) continue;  // not on the face
    const int p = mc.polygon_of_edge[e];
    if (p < 0) continue;
    if (polygon >= 0 && p != polygon) return false;
    polygon = p;
  }
  return polygon >= 0;
}

}  // namespace octomesh::detail
