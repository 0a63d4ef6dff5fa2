// The top-down build cut into bricks and joined again (octree.h, "Bricks").
#include <algorithm>
#include <cstring>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <vector>

#include "octomesh/octree.h"

namespace octomesh {
namespace {

// A part's bytes: a header, then flat arrays, each with its length. Written and read on
// the same kind of machine (a cluster's nodes): host byte order, no conversion.
constexpr char magic[16] = "octomesh-part-2";

struct Writer {
  std::string out;
  template <class T>
  void put(const T& v) {
    static_assert(std::is_trivially_copyable_v<T>);
    out.append(reinterpret_cast<const char*>(&v), sizeof v);
  }
  // Vec3 and Qef are fixed-size Eigen data (no pointers); their bytes are their value.
  template <class T, class A>
  void put_array(const std::vector<T, A>& v) {
    put(static_cast<std::uint64_t>(v.size()));
    if (!v.empty()) out.append(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(T));
  }
};

struct Reader {
  const std::string& in;
  std::size_t at = 0;
  void need(std::size_t bytes) const {
    if (bytes > in.size() - at) throw std::invalid_argument("an octree part ends early (truncated or not a part)");
  }
  template <class T>
  T get() {
    need(sizeof(T));
    T v;
    std::memcpy(&v, in.data() + at, sizeof v);
    at += sizeof v;
    return v;
  }
  template <class T, class A>
  void get_array(std::vector<T, A>& v) {
    const auto n = get<std::uint64_t>();
    if (n > (in.size() - at) / sizeof(T)) throw std::invalid_argument("an octree part ends early (truncated or not a part)");
    v.resize(n);
    if (n > 0) std::memcpy(static_cast<void*>(v.data()), in.data() + at, n * sizeof(T));  // data() may be null
    at += n * sizeof(T);
  }
};

void check_level(const Frame& frame, const OctreeOptions& options, int level) {
  const int most = octree_brick_levels(frame, options);
  if (level < 0 || level > most)
    throw std::invalid_argument("bricks at octree level " + std::to_string(level) + ": the level must be 0 to " +
                                std::to_string(most) + " here (where the fine budget's regions are)");
}

/// The code of a part's brick; throws on bytes that are not a part.
std::uint64_t brick_code(const std::string& part) {
  Reader r{part};
  r.need(sizeof magic);
  if (std::memcmp(part.data(), magic, sizeof magic) != 0) throw std::invalid_argument("not an octree part");
  r.at = sizeof magic;
  r.get<std::uint32_t>();
  r.get<std::uint32_t>();
  return r.get<std::uint64_t>();
}

}  // namespace

std::uint64_t octree_part_code(const std::string& part) { return brick_code(part); }

int octree_brick_levels(const Frame& frame, const OctreeOptions& options) {
  return std::min(3, std::max(0, octree_depth(frame) - options.fine_levels));
}

std::vector<std::uint64_t> octree_bricks(const LazyHermite& grid, const OctreeOptions& options, int level) {
  check_level(grid.frame(), options, level);
  Octree tree;
  tree.depth_ = octree_depth(grid.frame());
  tree.decided_.resize(tree.depth_ + 1);
  std::vector<Octree::Candidate> cut;
  tree.grow(grid, options, 0, {{0, 0}}, true, level, &cut);
  std::vector<std::uint64_t> codes;
  for (const auto& c : cut) codes.push_back(c.code);
  return codes;
}

Octree build_octree_brick_tree(const LazyHermite& grid, const OctreeOptions& options, int level, std::uint64_t code) {
  check_level(grid.frame(), options, level);
  if (code >> (3 * level) != 0)  // level <= 3 (check_level)
    throw std::invalid_argument("brick " + std::to_string(code) + " is not a node of octree level " + std::to_string(level));
  Octree tree;
  const int D = tree.depth_ = octree_depth(grid.frame());
  tree.decided_.resize(D + 1);
  // Its ancestors, internal, so that finish() walks down to it.
  for (int L = 0; L < level; ++L) {
    tree.decided_[L].code.push_back(code >> (3 * (level - L)));
    tree.decided_[L].leaf.push_back(0);
  }
  tree.grow(grid, options, level, {{code, 0}}, true);
  tree.finish(grid, options);
  return tree;
}

std::string octree_brick_bytes(const Octree& tree, int level, std::uint64_t code, const Octree::BuildStats* built,
                               const std::vector<std::uint32_t>* triangle_ids) {
  const int D = tree.depth_;
  Writer w;
  w.out.append(magic, sizeof magic);
  w.put(static_cast<std::uint32_t>(D));
  w.put(static_cast<std::uint32_t>(level));
  w.put(code);
  const Octree::BuildStats& b = built ? *built : tree.build_stats_;
  for (const std::size_t v : {b.target_nodes, b.fine_nodes, b.stopped_regions, b.stopped_nodes, tree.build_stats_.blind_cells})
    w.put(static_cast<std::uint64_t>(v));
  w.put(static_cast<std::int32_t>(b.stopped_level));
  w.put(static_cast<std::uint64_t>(tree.regions_.size()));
  for (const auto& [c, g] : tree.regions_) {
    w.put(c);
    w.put(static_cast<std::uint64_t>(g.target));
    w.put(static_cast<std::uint64_t>(g.fine));
    w.put(static_cast<std::int32_t>(g.stopped));
  }
  for (int L = level; L <= D; ++L) {
    w.put_array(tree.decided_[L].code);
    w.put_array(tree.decided_[L].leaf);
    const Octree::Level& l = tree.levels_[L];
    w.put_array(l.code);
    w.put_array(l.leaf);
    w.put_array(l.corner_case);
    // The vertex counts (the offsets are the whole tree's).
    std::vector<std::uint32_t> counts(l.code.size());
    for (std::size_t n = 0; n < counts.size(); ++n) counts[n] = l.first_vertex[n + 1] - l.first_vertex[n];
    w.put_array(counts);
  }
  // The vertices: the brick's leaves are all at or below its level, so these are theirs,
  // level by level in code order.
  w.put_array(tree.positions_);
  w.put_array(tree.normals_);
  w.put_array(tree.errors_);
  w.put_array(tree.qefs_);
  // The unresolved triangles in the run's numbering (a share keeps the run's order, so
  // they stay sorted).
  std::vector<std::uint32_t> unresolved = tree.unresolved_triangles_;
  if (triangle_ids && !triangle_ids->empty())
    for (std::uint32_t& t : unresolved) {
      if (t >= triangle_ids->size()) throw std::invalid_argument("an unresolved triangle beyond the brick's share");
      t = (*triangle_ids)[t];
    }
  w.put_array(unresolved);
  return std::move(w.out);
}

Octree join_octree_bricks(const LazyHermite& grid, const OctreeOptions& options, int level,
                          std::vector<std::string> parts) {
  check_level(grid.frame(), options, level);
  Octree tree;
  const int D = tree.depth_ = octree_depth(grid.frame());
  tree.decided_.resize(D + 1);
  std::vector<Octree::Candidate> cut;
  tree.grow(grid, options, 0, {{0, 0}}, true, level, &cut);

  // Each part read into its own small tree (levels from `level` down), in code order.
  struct Part {
    std::uint64_t code;
    std::vector<Octree::Level> decided, levels;  // index L - level
    std::vector<Vec3> positions, normals;
    std::vector<double> errors;
    std::vector<Qef> qefs;
  };
  std::vector<Part> read(parts.size());
  for (std::size_t i = 0; i < parts.size(); ++i) {
    Part& p = read[i];
    p.code = brick_code(parts[i]);
    Reader r{parts[i]};
    r.at = sizeof magic;
    if (r.get<std::uint32_t>() != static_cast<std::uint32_t>(D) || r.get<std::uint32_t>() != static_cast<std::uint32_t>(level))
      throw std::invalid_argument("the part of brick " + std::to_string(p.code) + " is of another octree (depth or level)");
    r.get<std::uint64_t>();
    Octree::BuildStats& b = tree.build_stats_;
    b.target_nodes += r.get<std::uint64_t>();
    b.fine_nodes += r.get<std::uint64_t>();
    b.stopped_regions += r.get<std::uint64_t>();
    b.stopped_nodes += r.get<std::uint64_t>();
    b.blind_cells += r.get<std::uint64_t>();
    const int stopped = r.get<std::int32_t>();
    if (stopped >= 0 && (b.stopped_level < 0 || stopped < b.stopped_level)) b.stopped_level = stopped;
    const auto regions = r.get<std::uint64_t>();
    for (std::uint64_t k = 0; k < regions; ++k) {
      const auto c = r.get<std::uint64_t>();
      Octree::Region g;
      g.target = r.get<std::uint64_t>();
      g.fine = r.get<std::uint64_t>();
      g.stopped = r.get<std::int32_t>();
      tree.regions_[c] = g;
    }
    p.decided.resize(D + 1 - level);
    p.levels.resize(D + 1 - level);
    for (int L = level; L <= D; ++L) {
      Octree::Level& d = p.decided[L - level];
      r.get_array(d.code);
      r.get_array(d.leaf);
      Octree::Level& l = p.levels[L - level];
      r.get_array(l.code);
      r.get_array(l.leaf);
      r.get_array(l.corner_case);
      r.get_array(l.first_vertex);  // counts here
      if (d.leaf.size() != d.code.size() || l.leaf.size() != l.code.size() || l.corner_case.size() != l.code.size() ||
          l.first_vertex.size() != l.code.size())
        throw std::invalid_argument("the part of brick " + std::to_string(p.code) + " is malformed");
    }
    r.get_array(p.positions);
    r.get_array(p.normals);
    r.get_array(p.errors);
    r.get_array(p.qefs);
    std::vector<std::uint32_t> unresolved;
    r.get_array(unresolved);
    tree.unresolved_triangles_.insert(tree.unresolved_triangles_.end(), unresolved.begin(), unresolved.end());
    std::size_t vertices = 0;
    for (const auto& l : p.levels)
      for (const std::uint32_t c : l.first_vertex) vertices += c;
    if (p.normals.size() != p.positions.size() || p.errors.size() != p.positions.size() ||
        p.qefs.size() != p.positions.size() || vertices != p.positions.size() || r.at != parts[i].size())
      throw std::invalid_argument("the part of brick " + std::to_string(p.code) + " is malformed");
    std::string().swap(parts[i]);  // read: its bytes are not needed again
  }
  std::sort(read.begin(), read.end(), [](const Part& a, const Part& b) { return a.code < b.code; });
  for (std::size_t i = 0; i < read.size(); ++i) {
    if (i > 0 && read[i].code == read[i - 1].code)
      throw std::invalid_argument("brick " + std::to_string(read[i].code) + " has two parts");
    if (i >= cut.size() || read[i].code != cut[i].code) {
      const bool unknown = std::none_of(cut.begin(), cut.end(), [&](const auto& c) { return c.code == read[i].code; });
      throw std::invalid_argument(unknown ? "brick " + std::to_string(read[i].code) + " is not a brick of this run"
                                          : "the part of brick " + std::to_string(cut[i].code) + " is missing");
    }
  }
  if (read.size() < cut.size()) throw std::invalid_argument("the part of brick " + std::to_string(cut[read.size()].code) + " is missing");

  // The bricks' nodes, level by level in code order (bricks hold disjoint, ordered ranges
  // of codes), as the tree finish() takes leaves and vertices from.
  tree.levels_.assign(D + 1, Octree::Level{});
  std::vector<std::size_t> offset(read.size(), 0);  // into each part's vertex arrays
  std::size_t all_vertices = tree.positions_.size();
  for (const Part& p : read) all_vertices += p.positions.size();
  tree.positions_.reserve(all_vertices);
  tree.normals_.reserve(all_vertices);
  tree.errors_.reserve(all_vertices);
  tree.qefs_.reserve(all_vertices);
  for (int L = 0; L <= D; ++L) {
    Octree::Level& d = tree.decided_[L];
    Octree::Level& l = tree.levels_[L];
    std::uint32_t end = static_cast<std::uint32_t>(tree.positions_.size());
    l.first_vertex.assign(1, end);
    if (L < level) continue;
    for (std::size_t i = 0; i < read.size(); ++i) {
      const Octree::Level& pd = read[i].decided[L - level];
      d.code.insert(d.code.end(), pd.code.begin(), pd.code.end());
      d.leaf.insert(d.leaf.end(), pd.leaf.begin(), pd.leaf.end());
      const Octree::Level& pl = read[i].levels[L - level];
      l.code.insert(l.code.end(), pl.code.begin(), pl.code.end());
      l.leaf.insert(l.leaf.end(), pl.leaf.begin(), pl.leaf.end());
      l.corner_case.insert(l.corner_case.end(), pl.corner_case.begin(), pl.corner_case.end());
      std::size_t count = 0;
      for (const std::uint32_t c : pl.first_vertex) {  // the counts
        end += c;
        count += c;
        l.first_vertex.push_back(end);
      }
      const auto from = static_cast<std::ptrdiff_t>(offset[i]), to = static_cast<std::ptrdiff_t>(offset[i] + count);
      tree.positions_.insert(tree.positions_.end(), read[i].positions.begin() + from, read[i].positions.begin() + to);
      tree.normals_.insert(tree.normals_.end(), read[i].normals.begin() + from, read[i].normals.begin() + to);
      tree.errors_.insert(tree.errors_.end(), read[i].errors.begin() + from, read[i].errors.begin() + to);
      tree.qefs_.insert(tree.qefs_.end(), read[i].qefs.begin() + from, read[i].qefs.begin() + to);
      offset[i] += count;
    }
  }
  tree.sort_unresolved();
  tree.finish(grid, options);
  return tree;
}

}  // namespace octomesh
