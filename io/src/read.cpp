#include <tbb/parallel_for.h>
#include <tbb/parallel_sort.h>

#include <algorithm>
#include <array>
#include <bit>
#include <cstring>
#include <fstream>
#include <limits>
#include <numeric>
#include <unordered_map>
#include <unordered_set>

#include "readers.h"

namespace octomesh {

MeshFormat format_of(const std::filesystem::path& path) {
  std::string ext = path.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
  if (ext == ".stl") return MeshFormat::stl;
  if (ext == ".obj") return MeshFormat::obj;
  if (ext == ".ply") return MeshFormat::ply;
  if (ext == ".off") return MeshFormat::off;
  throw InputError(path, 0, "unknown mesh format '" + ext + "' (expected .stl, .obj, .ply or .off)");
}

namespace detail {

void append_fan(TriangleMesh& mesh, const std::uint32_t* poly, std::size_t n) {
  for (std::size_t i = 1; i + 1 < n; ++i) {
    mesh.tri.push_back(poly[0]);
    mesh.tri.push_back(poly[i]);
    mesh.tri.push_back(poly[i + 1]);
  }
}

namespace {

bool zero_area(const TriangleMesh& m, std::uint32_t a, std::uint32_t b, std::uint32_t c) {
  const double* p = &m.xyz[3 * a];
  const double* q = &m.xyz[3 * b];
  const double* r = &m.xyz[3 * c];
  const double u[3] = {q[0] - p[0], q[1] - p[1], q[2] - p[2]};
  const double v[3] = {r[0] - p[0], r[1] - p[1], r[2] - p[2]};
  const double n[3] = {u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]};
  const double n2 = n[0] * n[0] + n[1] * n[1] + n[2] * n[2];
  const double uu = u[0] * u[0] + u[1] * u[1] + u[2] * u[2];
  const double vv = v[0] * v[0] + v[1] * v[1] + v[2] * v[2];
  // |u x v|^2 = |u|^2 |v|^2 sin^2: zero area up to rounding of the products.
  return n2 <= 1e-24 * uu * vv;
}

}  // namespace

/// Caps (three distinct corners on one line) resolved where the surface stays closed: a
/// cap (a, b, c) whose middle corner c lies on its long edge a -> b is dropped and the one
/// triangle across that edge, (b, a, d), is split at c into (b, c, d) and (c, a, d), the
/// same point set. Dropped alone, a cap leaves a slit, and the slits of caps that meet
/// (BRepMesh's fans of caps around a cone's apex or along a degenerate face) tangle the
/// boundary loops that hole filling traces. Passes repeat while they resolve some (a cap
/// whose neighbour is a cap waits for it); the caps left are dropped as before.
/// `origin` holds each triangle's index before (the appended halves their neighbour's).
/// Returns how many caps were resolved.
std::size_t resolve_caps(TriangleMesh& mesh, std::vector<std::uint8_t>& fate, std::vector<std::uint32_t>& origin,
                         std::uint8_t keep, std::uint8_t degenerate) {
  std::vector<std::uint32_t> caps;
  for (std::size_t t = 0; t < fate.size(); ++t) {
    const std::uint32_t a = mesh.tri[3 * t], b = mesh.tri[3 * t + 1], c = mesh.tri[3 * t + 2];
    if (fate[t] == degenerate && a != b && b != c && a != c) caps.push_back(static_cast<std::uint32_t>(t));
  }
  auto length2 = [&](std::uint32_t p, std::uint32_t q) {
    double l = 0;
    for (int k = 0; k < 3; ++k) l += (mesh.xyz[3 * q + k] - mesh.xyz[3 * p + k]) * (mesh.xyz[3 * q + k] - mesh.xyz[3 * p + k]);
    return l;
  };
  auto key = [](std::uint32_t p, std::uint32_t q) { return std::uint64_t(p) << 32 | q; };
  constexpr std::uint32_t none = std::numeric_limits<std::uint32_t>::max(), twice = none - 1;
  std::size_t resolved = 0;
  // Unresolved caps, by triangle: their edges are owners too (a cap's neighbour may be a
  // cap, which it waits for).
  std::vector<std::uint8_t> open_cap(fate.size(), 0);
  for (const std::uint32_t t : caps) open_cap[t] = 1;
  for (int pass = 0; pass < 8 && !caps.empty(); ++pass) {
    // Each cap's long edge a -> b (rotated to the front) and the owners of b -> a.
    std::unordered_map<std::uint64_t, std::uint32_t> owner;
    for (const std::uint32_t t : caps) {
      std::uint32_t* v = &mesh.tri[3 * t];
      const double l0 = length2(v[0], v[1]), l1 = length2(v[1], v[2]), l2 = length2(v[2], v[0]);
      if (l1 > l0 && l1 >= l2) std::rotate(v, v + 1, v + 3);
      else if (l2 > l0 && l2 > l1) std::rotate(v, v + 2, v + 3);
      owner.emplace(key(v[1], v[0]), none);
    }
    for (std::size_t t = 0; t < fate.size(); ++t) {
      if (fate[t] != keep && !open_cap[t]) continue;
      for (int k = 0; k < 3; ++k) {
        const auto it = owner.find(key(mesh.tri[3 * t + k], mesh.tri[3 * t + (k + 1) % 3]));
        if (it != owner.end()) it->second = it->second == none ? static_cast<std::uint32_t>(t) : twice;
      }
    }
    const std::size_t before = resolved;
    std::vector<std::uint32_t> waiting;
    std::unordered_set<std::uint32_t> split;  // neighbours split in this pass
    for (const std::uint32_t t : caps) {
      const std::uint32_t a = mesh.tri[3 * t], b = mesh.tri[3 * t + 1], c = mesh.tri[3 * t + 2];
      const std::uint32_t n = owner.at(key(b, a));
      // An open edge or an edge of three or more faces: the cap is dropped.
      if (n == none || n == twice) continue;
      // The neighbour is a cap (resolved in this pass or not) or was split in this pass:
      // the next pass sees it anew.
      if (fate[n] != keep || split.count(n)) {
        waiting.push_back(t);
        continue;
      }
      std::uint32_t* w = &mesh.tri[3 * n];
      while (w[0] != b) std::rotate(w, w + 1, w + 3);  // (b, a, d)
      const std::uint32_t d = w[2];
      if (d == c) continue;
      split.insert(n);
      open_cap[t] = 0;
      w[1] = c;  // (b, c, d)
      mesh.tri.insert(mesh.tri.end(), {c, a, d});
      origin.push_back(origin[n]);
      fate.push_back(keep);
      open_cap.push_back(0);
      for (const std::size_t h : {std::size_t(n), fate.size() - 1})
        if (zero_area(mesh, mesh.tri[3 * h], mesh.tri[3 * h + 1], mesh.tri[3 * h + 2])) {
          fate[h] = degenerate;
          open_cap[h] = 1;
          waiting.push_back(static_cast<std::uint32_t>(h));
        }
      ++resolved;
    }
    if (resolved == before) break;  // no progress
    caps = std::move(waiting);
  }
  return resolved;
}

void clean_triangles(TriangleMesh& mesh, ReadStats& stats, std::vector<std::uint32_t>* kept) {
  // Each triangle's sorted corners; the first of equal keys is kept (a sort of the keys
  // with their indices finds the others: 1.3M triangles in 0.15 s, against 0.7 s through
  // a hash set).
  const std::size_t nt = mesh.tri.size() / 3;
  constexpr std::uint8_t keep = 0, degenerate = 1, duplicate = 2;
  std::vector<std::uint8_t> fate(nt, keep);
  std::vector<std::pair<std::array<std::uint32_t, 3>, std::uint32_t>> keys(nt);
  tbb::parallel_for(std::size_t(0), nt, [&](std::size_t t) {
    const std::uint32_t a = mesh.tri[3 * t], b = mesh.tri[3 * t + 1], c = mesh.tri[3 * t + 2];
    if (a == b || b == c || a == c || zero_area(mesh, a, b, c)) fate[t] = degenerate;
    std::array<std::uint32_t, 3> key{a, b, c};
    std::sort(key.begin(), key.end());
    keys[t] = {key, static_cast<std::uint32_t>(t)};
  });
  tbb::parallel_sort(keys.begin(), keys.end());
  for (std::size_t i = 0, first = 0; i < nt; ++i) {
    const std::uint32_t t = keys[i].second;
    if (fate[t] == degenerate) continue;
    // keys are sorted by index within equal corners: the first kept one is the original
    if (i > 0 && keys[i].first == keys[first].first && fate[keys[first].second] == keep) {
      fate[t] = duplicate;
      continue;
    }
    first = i;
  }
  std::vector<std::pair<std::array<std::uint32_t, 3>, std::uint32_t>>().swap(keys);
  std::vector<std::uint32_t> origin;
  if (std::find(fate.begin(), fate.end(), degenerate) != fate.end()) {
    origin.resize(nt);
    std::iota(origin.begin(), origin.end(), 0u);
    stats.caps_resolved += resolve_caps(mesh, fate, origin, keep, degenerate);
  }
  std::size_t out = 0;
  if (kept) kept->clear();
  for (std::size_t t = 0; t < fate.size(); ++t) {
    if (fate[t] == degenerate) {
      ++stats.degenerate_dropped;
      continue;
    }
    if (fate[t] == duplicate) {
      ++stats.duplicates_dropped;
      continue;
    }
    for (int c = 0; c < 3; ++c) mesh.tri[out++] = mesh.tri[3 * t + c];
    if (kept) kept->push_back(origin.empty() ? static_cast<std::uint32_t>(t) : origin[t]);
  }
  mesh.tri.resize(out);
  // Drop vertices no triangle uses, so bounds and outputs see only the surface.
  std::vector<std::uint32_t> remap(mesh.vertex_count(), std::numeric_limits<std::uint32_t>::max());
  std::vector<double> xyz;
  xyz.reserve(mesh.xyz.size());
  for (std::uint32_t& v : mesh.tri) {
    if (remap[v] == std::numeric_limits<std::uint32_t>::max()) {
      remap[v] = static_cast<std::uint32_t>(xyz.size() / 3);
      xyz.insert(xyz.end(), mesh.xyz.begin() + 3 * v, mesh.xyz.begin() + 3 * v + 3);
    }
    v = remap[v];
  }
  mesh.xyz = std::move(xyz);
}

// ---- STL ------------------------------------------------------------------

namespace {

struct PositionHash {
  std::size_t operator()(const std::array<double, 3>& p) const {
    std::uint64_t h = 0;
    for (double v : p) {
      if (v == 0) v = 0;  // -0 and +0 weld
      h = (h ^ std::bit_cast<std::uint64_t>(v)) * 0x100000001B3ull + 0x9E3779B97F4A7C15ull;
    }
    return static_cast<std::size_t>(h ^ (h >> 31));
  }
};

/// Builds an indexed mesh from STL's independent triangles by welding equal positions.
class Welder {
 public:
  explicit Welder(std::size_t triangles) { map_.reserve(triangles); }
  std::uint32_t add(TriangleMesh& mesh, std::array<double, 3> p, ReadStats& stats) {
    for (double& v : p)
      if (v == 0) v = 0;
    auto [it, inserted] = map_.try_emplace(p, static_cast<std::uint32_t>(mesh.vertex_count()));
    if (inserted)
      mesh.xyz.insert(mesh.xyz.end(), p.begin(), p.end());
    else
      ++stats.vertices_welded;
    return it->second;
  }

 private:
  std::unordered_map<std::array<double, 3>, std::uint32_t, PositionHash> map_;
};

TriangleMesh read_stl_binary(const std::filesystem::path& file, std::string_view data, const ReadOptions& o,
                             ReadStats& stats) {
  std::uint32_t n = 0;
  std::memcpy(&n, data.data() + 80, 4);
  TriangleMesh mesh;
  mesh.tri.reserve(3ull * n);
  Welder weld(n);
  for (std::uint32_t t = 0; t < n; ++t) {
    const char* rec = data.data() + 84 + 50ull * t;
    std::uint32_t idx[3];
    for (int v = 0; v < 3; ++v) {
      float f[3];
      std::memcpy(f, rec + 12 + 12 * v, 12);
      std::array<double, 3> p{f[0], f[1], f[2]};
      for (double c : p)
        if (!coordinate_ok(c, o.max_abs_coordinate))
          throw InputError(file, 0,
                           "triangle " + std::to_string(t) + ": coordinate " + std::to_string(c) +
                               " is not finite or out of range");
      idx[v] = weld.add(mesh, p, stats);
    }
    mesh.tri.insert(mesh.tri.end(), idx, idx + 3);
  }
  stats.faces_read = stats.triangles_read = n;
  return mesh;
}

TriangleMesh read_stl_ascii(const std::filesystem::path& file, std::string_view data, const ReadOptions& o,
                            ReadStats& stats) {
  TextCursor cur(file, data, false);
  TriangleMesh mesh;
  Welder weld(data.size() / 200);
  auto expect = [&](std::string_view word) {
    std::string_view tok = cur.token();
    if (tok != word)
      cur.fail("expected '" + std::string(word) + "', found '" +
               std::string(tok.empty() ? std::string_view("end of file") : tok) + "'");
  };
  expect("solid");
  cur.skip_line();  // the solid's name
  for (;;) {
    std::string_view tok = cur.token();
    if (tok == "endsolid") break;
    if (tok.empty()) cur.fail("file ends before 'endsolid'");
    if (tok != "facet") cur.fail("expected 'facet' or 'endsolid', found '" + std::string(tok) + "'");
    expect("normal");
    for (int i = 0; i < 3; ++i) cur.number(cur.token(), "facet normal component");
    expect("outer");
    expect("loop");
    std::uint32_t idx[3];
    for (int v = 0; v < 3; ++v) {
      expect("vertex");
      std::array<double, 3> p;
      for (double& c : p) c = cur.coordinate(cur.token(), o.max_abs_coordinate);
      idx[v] = weld.add(mesh, p, stats);
    }
    tok = cur.token();
    if (tok == "vertex") cur.fail("facet has more than three vertices (STL facets are triangles)");
    if (tok != "endloop") cur.fail("expected 'endloop', found '" + std::string(tok) + "'");
    expect("endfacet");
    mesh.tri.insert(mesh.tri.end(), idx, idx + 3);
    ++stats.faces_read;
  }
  stats.triangles_read = stats.faces_read;
  return mesh;
}

}  // namespace

TriangleMesh read_stl(const std::filesystem::path& file, std::string_view data, const ReadOptions& o,
                      ReadStats& stats) {
  // A binary STL is 84 + 50 N bytes; its 80-byte header may well start with "solid",
  // so the size decides, and only a file of another size that starts with "solid" is text.
  if (data.size() >= 84) {
    std::uint32_t n = 0;
    std::memcpy(&n, data.data() + 80, 4);
    if (data.size() == 84 + 50ull * n) return read_stl_binary(file, data, o, stats);
  }
  std::size_t first = data.find_first_not_of(" \t\r\n");
  if (first != std::string_view::npos && data.substr(first, 5) == "solid") {
    return read_stl_ascii(file, data, o, stats);
  }
  if (data.size() < 84)
    throw InputError(file, 0, "not an STL file: " + std::to_string(data.size()) +
                                  " bytes is shorter than a binary STL header (84 bytes)");
  std::uint32_t n = 0;
  std::memcpy(&n, data.data() + 80, 4);
  throw InputError(file, 0,
                   "truncated or corrupt binary STL: the header declares " + std::to_string(n) +
                       " triangles (" + std::to_string(84 + 50ull * n) + " bytes) but the file has " +
                       std::to_string(data.size()) + " bytes");
}

}  // namespace detail

ReadResult read_mesh(const std::filesystem::path& path, const ReadOptions& options) {
  const MeshFormat format = format_of(path);
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec))
    throw InputError(path, 0, std::filesystem::exists(path, ec) ? "not a regular file" : "no such file");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path, 0, "cannot open for reading");
  std::string data;
  const auto size = std::filesystem::file_size(path, ec);
  if (ec) throw InputError(path, 0, "cannot read its size: " + ec.message());
  data.resize(size);
  if (size && !in.read(data.data(), static_cast<std::streamsize>(size)))
    throw InputError(path, 0, "read error");
  return read_mesh_data(data, format, path, options);
}

ReadResult read_mesh_data(std::string_view data, MeshFormat format, const std::filesystem::path& path,
                          const ReadOptions& options) {
  if (data.empty()) throw InputError(path, 0, "file is empty");
  ReadResult result;
  switch (format) {
    case MeshFormat::stl: result.mesh = detail::read_stl(path, data, options, result.stats); break;
    case MeshFormat::obj: result.mesh = detail::read_obj(path, data, options, result.stats); break;
    case MeshFormat::off: result.mesh = detail::read_off(path, data, options, result.stats); break;
    case MeshFormat::ply: result.mesh = detail::read_ply(path, data, options, result.stats); break;
  }
  if (!options.keep_all) detail::clean_triangles(result.mesh, result.stats);
  if (result.mesh.tri.empty()) {
    const auto& s = result.stats;
    throw InputError(path, 0,
                     s.triangles_read == 0
                         ? std::string("the file holds no triangles")
                         : "no valid triangle: all " + std::to_string(s.triangles_read) +
                               " triangles are degenerate or duplicates");
  }
  return result;
}

}  // namespace octomesh
