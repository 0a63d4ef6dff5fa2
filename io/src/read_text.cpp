#include <bit>
#include <cstring>
#include <limits>
#include <optional>
#include <vector>

#include "readers.h"

namespace octomesh::detail {

// ---- TextCursor -------------------------------------------------------------

bool TextCursor::skip(bool cross_lines) {
  while (pos_ < text_.size()) {
    const char c = text_[pos_];
    if (c == '\n') {
      if (!cross_lines) return false;
      ++line_;
      ++pos_;
    } else if (c == ' ' || c == '\t' || c == '\r' || c == '\f' || c == '\v') {
      ++pos_;
    } else if (comments_ && c == '#') {
      while (pos_ < text_.size() && text_[pos_] != '\n') ++pos_;
    } else {
      return true;
    }
  }
  return false;
}

namespace {
bool is_space(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\n' || c == '\f' || c == '\v'; }
}  // namespace

std::string_view TextCursor::token() {
  if (!skip_space()) return {};
  const std::size_t start = pos_;
  while (pos_ < text_.size() && !is_space(text_[pos_])) ++pos_;
  return text_.substr(start, pos_ - start);
}

std::string_view TextCursor::token_in_line() {
  if (!skip_space_in_line()) return {};
  const std::size_t start = pos_;
  while (pos_ < text_.size() && !is_space(text_[pos_])) ++pos_;
  return text_.substr(start, pos_ - start);
}

void TextCursor::skip_line() {
  while (pos_ < text_.size() && text_[pos_] != '\n') ++pos_;
  if (pos_ < text_.size()) {
    ++pos_;
    ++line_;
  }
}

double TextCursor::number(std::string_view tok, const char* what) const {
  if (tok.empty()) fail(std::string("expected ") + what + ", found the end of the " + (at_end() ? "file" : "line"));
  double v = 0;
  const char* first = tok.data();
  if (*first == '+') ++first;  // from_chars does not take a leading '+'
  auto [ptr, ec] = std::from_chars(first, tok.data() + tok.size(), v);
  if (ec == std::errc::result_out_of_range) fail(std::string(what) + " '" + std::string(tok) + "' is out of range");
  if (ec != std::errc() || ptr != tok.data() + tok.size())
    fail(std::string("expected ") + what + ", found '" + std::string(tok) + "'");
  return v;
}

double TextCursor::coordinate(std::string_view tok, double max_abs) const {
  const double v = number(tok, "a coordinate");
  if (!coordinate_ok(v, max_abs))
    fail("coordinate '" + std::string(tok) + "' is " + (std::isfinite(v) ? "out of range" : "not finite"));
  return v;
}

long long TextCursor::integer(std::string_view tok, const char* what) const {
  if (tok.empty()) fail(std::string("expected ") + what + ", found the end of the " + (at_end() ? "file" : "line"));
  long long v = 0;
  const char* first = tok.data();
  if (*first == '+') ++first;
  auto [ptr, ec] = std::from_chars(first, tok.data() + tok.size(), v);
  if (ec != std::errc() || ptr != tok.data() + tok.size())
    fail(std::string("expected ") + what + ", found '" + std::string(tok) + "'");
  return v;
}

// ---- OBJ --------------------------------------------------------------------

TriangleMesh read_obj(const std::filesystem::path& file, std::string_view data, const ReadOptions& o,
                      ReadStats& stats) {
  TextCursor cur(file, data, true);
  TriangleMesh mesh;
  std::vector<std::uint32_t> poly;
  // Faces may refer to vertices defined later only through positive indices; check at the end.
  struct Pending {
    std::size_t line;
    long long index;
  };
  std::vector<Pending> forward;
  while (cur.skip_space()) {
    const std::string_view kw = cur.token_in_line();
    if (kw == "v") {
      for (int a = 0; a < 3; ++a) mesh.xyz.push_back(cur.coordinate(cur.token_in_line(), o.max_abs_coordinate));
      cur.skip_line();  // optional w and colours
    } else if (kw == "f") {
      poly.clear();
      for (std::string_view tok = cur.token_in_line(); !tok.empty(); tok = cur.token_in_line()) {
        const std::string_view idx = tok.substr(0, tok.find('/'));
        long long i = cur.integer(idx, "a vertex index");
        const long long nv = static_cast<long long>(mesh.vertex_count());
        if (i < 0) {
          i += nv;  // relative to the vertices read so far
          if (i < 0) cur.fail("vertex index " + std::string(idx) + " refers before the first vertex");
        } else if (i == 0) {
          cur.fail("vertex index 0 (OBJ indices start at 1)");
        } else {
          --i;
          if (i >= nv) forward.push_back({cur.line(), i});
        }
        if (i > std::numeric_limits<std::uint32_t>::max()) cur.fail("vertex index " + std::string(idx) + " is too large");
        poly.push_back(static_cast<std::uint32_t>(i));
      }
      if (poly.size() < 3) cur.fail("face with " + std::to_string(poly.size()) + " vertices (at least 3 needed)");
      append_fan(mesh, poly.data(), poly.size());
      ++stats.faces_read;
      cur.skip_line();
    } else {
      cur.skip_line();  // vt, vn, g, o, s, usemtl, mtllib, l, p, ...: not geometry we mesh
    }
  }
  for (const Pending& p : forward)
    if (p.index >= static_cast<long long>(mesh.vertex_count()))
      throw InputError(file, p.line,
                       "vertex index " + std::to_string(p.index + 1) + " is out of range (the file has " +
                           std::to_string(mesh.vertex_count()) + " vertices)");
  stats.triangles_read = mesh.triangle_count();
  return mesh;
}

// ---- OFF --------------------------------------------------------------------

TriangleMesh read_off(const std::filesystem::path& file, std::string_view data, const ReadOptions& o,
                      ReadStats& stats) {
  TextCursor cur(file, data, true);
  std::string_view head = cur.token();
  // "OFF" may carry prefixes (C, N, ST) and the counts may follow on the same line.
  if (head.size() < 3 || head.substr(head.size() - 3) != "OFF")
    cur.fail("expected the 'OFF' header, found '" + std::string(head) + "'");
  if (head.find('4') != std::string_view::npos || head.find('n') != std::string_view::npos)
    cur.fail("unsupported OFF variant '" + std::string(head) + "' (only 3D OFF is read)");
  const long long nv = cur.integer(cur.token(), "the vertex count");
  const long long nf = cur.integer(cur.token(), "the face count");
  cur.integer(cur.token(), "the edge count");
  if (nv < 0 || nf < 0) cur.fail("negative vertex or face count");
  // Each vertex needs at least 6 characters and each face 8: refuse counts the file cannot hold.
  if (static_cast<unsigned long long>(nv) > data.size() / 6 || static_cast<unsigned long long>(nf) > data.size() / 8)
    cur.fail("the header declares " + std::to_string(nv) + " vertices and " + std::to_string(nf) +
             " faces, more than a file of " + std::to_string(data.size()) + " bytes can hold");
  cur.skip_line();
  TriangleMesh mesh;
  mesh.xyz.reserve(3 * static_cast<std::size_t>(nv));
  for (long long v = 0; v < nv; ++v) {
    if (!cur.skip_space()) cur.fail("file ends after " + std::to_string(v) + " of " + std::to_string(nv) + " vertices");
    for (int a = 0; a < 3; ++a) mesh.xyz.push_back(cur.coordinate(cur.token_in_line(), o.max_abs_coordinate));
    cur.skip_line();  // colours, texture coordinates
  }
  std::vector<std::uint32_t> poly;
  for (long long f = 0; f < nf; ++f) {
    if (!cur.skip_space()) cur.fail("file ends after " + std::to_string(f) + " of " + std::to_string(nf) + " faces");
    const long long n = cur.integer(cur.token_in_line(), "a face's vertex count");
    if (n < 3) cur.fail("face with " + std::to_string(n) + " vertices (at least 3 needed)");
    if (n > 1'000'000) cur.fail("face with " + std::to_string(n) + " vertices");
    poly.clear();
    for (long long k = 0; k < n; ++k) {
      const long long i = cur.integer(cur.token_in_line(), "a vertex index");
      if (i < 0 || i >= nv)
        cur.fail("vertex index " + std::to_string(i) + " is out of range (0.." + std::to_string(nv - 1) + ")");
      poly.push_back(static_cast<std::uint32_t>(i));
    }
    append_fan(mesh, poly.data(), poly.size());
    ++stats.faces_read;
    cur.skip_line();  // face colour
  }
  if (cur.skip_space()) cur.fail("unexpected data after the " + std::to_string(nf) + " declared faces");
  stats.triangles_read = mesh.triangle_count();
  return mesh;
}

// ---- PLY --------------------------------------------------------------------

namespace {

enum class PlyType { i8, u8, i16, u16, i32, u32, f32, f64 };

std::optional<PlyType> ply_type(std::string_view s) {
  if (s == "char" || s == "int8") return PlyType::i8;
  if (s == "uchar" || s == "uint8") return PlyType::u8;
  if (s == "short" || s == "int16") return PlyType::i16;
  if (s == "ushort" || s == "uint16") return PlyType::u16;
  if (s == "int" || s == "int32") return PlyType::i32;
  if (s == "uint" || s == "uint32") return PlyType::u32;
  if (s == "float" || s == "float32") return PlyType::f32;
  if (s == "double" || s == "float64") return PlyType::f64;
  return std::nullopt;
}

std::size_t ply_size(PlyType t) {
  switch (t) {
    case PlyType::i8:
    case PlyType::u8: return 1;
    case PlyType::i16:
    case PlyType::u16: return 2;
    case PlyType::i32:
    case PlyType::u32:
    case PlyType::f32: return 4;
    case PlyType::f64: return 8;
  }
  return 0;
}

struct PlyProperty {
  std::string name;
  bool list = false;
  PlyType count_type = PlyType::u8;
  PlyType type = PlyType::f32;
};

struct PlyElement {
  std::string name;
  unsigned long long count = 0;
  std::vector<PlyProperty> props;
  std::size_t line = 0;
};

enum class PlyFormat { ascii, little, big };

/// Reads values of a PLY body, text or binary, with the position for messages.
class PlyBody {
 public:
  PlyBody(const std::filesystem::path& file, std::string_view data, std::size_t body, std::size_t line,
          PlyFormat format)
      : file_(file), data_(data), pos_(body), format_(format), text_(file, data.substr(body), false, line) {}

  double value(PlyType t, const PlyElement& e, unsigned long long index) {
    if (format_ == PlyFormat::ascii) {
      const std::string_view tok = text_.token();
      if (tok.empty())
        throw InputError(file_, text_.line(),
                         "file ends inside " + e.name + " " + std::to_string(index) + " (the header declares " +
                             std::to_string(e.count) + ")");
      const bool is_float = t == PlyType::f32 || t == PlyType::f64;
      return is_float ? text_.number(tok, "a number") : static_cast<double>(text_.integer(tok, "an integer"));
    }
    const std::size_t n = ply_size(t);
    if (pos_ + n > data_.size())
      throw InputError(file_, 0,
                       "binary PLY ends inside " + e.name + " " + std::to_string(index) + " of " +
                           std::to_string(e.count) + " declared");
    unsigned char b[8];
    std::memcpy(b, data_.data() + pos_, n);
    pos_ += n;
    const bool swap = (format_ == PlyFormat::big) == (std::endian::native == std::endian::little);
    if (swap)
      for (std::size_t i = 0; i < n / 2; ++i) std::swap(b[i], b[n - 1 - i]);
    switch (t) {
      case PlyType::i8: return static_cast<std::int8_t>(b[0]);
      case PlyType::u8: return b[0];
      case PlyType::i16: return load<std::int16_t>(b);
      case PlyType::u16: return load<std::uint16_t>(b);
      case PlyType::i32: return load<std::int32_t>(b);
      case PlyType::u32: return load<std::uint32_t>(b);
      case PlyType::f32: return load<float>(b);
      case PlyType::f64: return load<double>(b);
    }
    return 0;
  }

  bool rest_is_empty() {
    if (format_ == PlyFormat::ascii) return !text_.skip_space();
    return pos_ == data_.size();
  }
  std::size_t line() const { return format_ == PlyFormat::ascii ? text_.line() : 0; }
  bool ascii() const { return format_ == PlyFormat::ascii; }

 private:
  template <class T>
  static double load(const unsigned char* b) {
    T v;
    std::memcpy(&v, b, sizeof v);
    return static_cast<double>(v);
  }
  const std::filesystem::path& file_;
  std::string_view data_;
  std::size_t pos_;
  PlyFormat format_;
  TextCursor text_;
};

}  // namespace

TriangleMesh read_ply(const std::filesystem::path& file, std::string_view data, const ReadOptions& o,
                      ReadStats& stats) {
  TextCursor cur(file, data, false);
  if (cur.token() != "ply") cur.fail("not a PLY file (expected 'ply' on the first line)");
  cur.skip_line();
  std::optional<PlyFormat> format;
  std::vector<PlyElement> elems;
  for (;;) {
    if (!cur.skip_space()) cur.fail("file ends inside the header (no 'end_header')");
    const std::string_view kw = cur.token_in_line();
    if (kw == "end_header") break;
    if (kw == "comment" || kw == "obj_info") {
      cur.skip_line();
      continue;
    }
    if (kw == "format") {
      const std::string_view f = cur.token_in_line();
      if (f == "ascii") format = PlyFormat::ascii;
      else if (f == "binary_little_endian") format = PlyFormat::little;
      else if (f == "binary_big_endian") format = PlyFormat::big;
      else cur.fail("unknown PLY format '" + std::string(f) + "'");
    } else if (kw == "element") {
      PlyElement e;
      e.name = std::string(cur.token_in_line());
      const long long n = cur.integer(cur.token_in_line(), "an element count");
      if (n < 0) cur.fail("negative count for element '" + e.name + "'");
      e.count = static_cast<unsigned long long>(n);
      e.line = cur.line();
      elems.push_back(std::move(e));
    } else if (kw == "property") {
      if (elems.empty()) cur.fail("property before any element");
      PlyProperty p;
      std::string_view t = cur.token_in_line();
      if (t == "list") {
        p.list = true;
        const std::string_view ct = cur.token_in_line();
        auto c = ply_type(ct);
        if (!c || *c == PlyType::f32 || *c == PlyType::f64)
          cur.fail("unknown or non-integer list count type '" + std::string(ct) + "'");
        p.count_type = *c;
        t = cur.token_in_line();
      }
      auto ty = ply_type(t);
      if (!ty) cur.fail("unknown property type '" + std::string(t) + "'");
      p.type = *ty;
      p.name = std::string(cur.token_in_line());
      if (p.name.empty()) cur.fail("property without a name");
      elems.back().props.push_back(std::move(p));
    } else {
      cur.fail("unexpected header line starting with '" + std::string(kw) + "'");
    }
    cur.skip_line();
  }
  if (!format) cur.fail("header has no 'format' line");
  cur.skip_line();  // the body starts right after "end_header\n"
  const std::size_t body = cur.offset();
  const std::size_t remaining = data.size() - body;

  // Refuse counts the file cannot hold before allocating anything for them.
  for (const PlyElement& e : elems) {
    std::size_t min_size = 0;
    for (const PlyProperty& p : e.props) min_size += p.list ? ply_size(p.count_type) : ply_size(p.type);
    if (*format == PlyFormat::ascii) min_size = 2 * e.props.size();
    if (min_size > 0 && e.count > remaining / min_size)
      throw InputError(file, e.line,
                       "element '" + e.name + "' declares " + std::to_string(e.count) +
                           " items, more than the remaining " + std::to_string(remaining) + " bytes can hold");
  }

  PlyBody in(file, data, body, cur.line(), *format);
  TriangleMesh mesh;
  std::vector<std::uint32_t> poly;
  bool have_vertices = false;
  unsigned long long nv = 0;
  for (const PlyElement& e : elems) {
    const bool is_vertex = e.name == "vertex";
    const bool is_face = e.name == "face";
    int xyz[3] = {-1, -1, -1};
    int indices = -1;
    for (std::size_t k = 0; k < e.props.size(); ++k) {
      const std::string& n = e.props[k].name;
      if (is_vertex && !e.props[k].list && (n == "x" || n == "y" || n == "z")) xyz[n[0] - 'x'] = static_cast<int>(k);
      if (is_face && e.props[k].list && (n == "vertex_indices" || n == "vertex_index")) indices = static_cast<int>(k);
    }
    if (is_vertex) {
      if (xyz[0] < 0 || xyz[1] < 0 || xyz[2] < 0)
        throw InputError(file, e.line, "element 'vertex' lacks an x, y or z property");
      have_vertices = true;
      nv = e.count;
      mesh.xyz.reserve(3 * e.count);
    }
    if (is_face && indices < 0) throw InputError(file, e.line, "element 'face' has no vertex_indices list");
    if (e.props.empty()) continue;  // items without properties take no bytes (found by the fuzzer: 2e9 of them)
    for (unsigned long long i = 0; i < e.count; ++i) {
      double pos[3] = {0, 0, 0};
      for (std::size_t k = 0; k < e.props.size(); ++k) {
        const PlyProperty& p = e.props[k];
        if (!p.list) {
          const double v = in.value(p.type, e, i);
          for (int a = 0; a < 3; ++a)
            if (is_vertex && static_cast<int>(k) == xyz[a]) {
              if (!coordinate_ok(v, o.max_abs_coordinate))
                throw InputError(file, in.line(),
                                 "vertex " + std::to_string(i) + ": coordinate " + std::to_string(v) +
                                     " is not finite or out of range");
              pos[a] = v;
            }
          continue;
        }
        const double count = in.value(p.count_type, e, i);
        if (count < 0 || count > 1e6)
          throw InputError(file, in.line(), e.name + " " + std::to_string(i) + ": list length " +
                                                std::to_string(static_cast<long long>(count)) + " is invalid");
        const bool take = is_face && static_cast<int>(k) == indices;
        if (take) poly.clear();
        for (long long c = 0; c < static_cast<long long>(count); ++c) {
          const double v = in.value(p.type, e, i);
          if (!take) continue;
          if (!have_vertices || v < 0 || v >= static_cast<double>(nv) || v != std::floor(v))
            throw InputError(file, in.line(),
                             "face " + std::to_string(i) + ": vertex index " + std::to_string(static_cast<long long>(v)) +
                                 " is out of range (" + std::to_string(nv) + " vertices)");
          poly.push_back(static_cast<std::uint32_t>(v));
        }
        if (take) {
          if (poly.size() < 3)
            throw InputError(file, in.line(),
                             "face " + std::to_string(i) + " has " + std::to_string(poly.size()) + " vertices");
          append_fan(mesh, poly.data(), poly.size());
          ++stats.faces_read;
        }
      }
      if (is_vertex) mesh.xyz.insert(mesh.xyz.end(), pos, pos + 3);
    }
  }
  if (!have_vertices) throw InputError(file, 0, "no 'vertex' element");
  if (!in.rest_is_empty())
    throw InputError(file, in.line(), "unexpected data after the declared elements (wrong element count?)");
  stats.triangles_read = mesh.triangle_count();
  return mesh;
}

}  // namespace octomesh::detail
