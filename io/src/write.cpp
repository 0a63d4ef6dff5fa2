#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <charconv>
#include <bit>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <string>

#include "octomesh/io.h"

namespace octomesh {
namespace {

/// A temporary file beside the target, removed unless committed by rename.
class TempFile {
 public:
  explicit TempFile(const std::filesystem::path& target) : target_(target) {
    std::string name = ".";
    name.append(target.filename().string()).append(".tmp.XXXXXX");
    std::string pattern = target.parent_path().empty() ? name : (target.parent_path() / name).string();
    const int fd = mkstemp(pattern.data());
    if (fd < 0) throw OutputError(target, std::string("cannot create a temporary file: ") + std::strerror(errno));
    path_ = pattern;
    // mkstemp makes the file private (0600); give it the mode a plain open would: the
    // old target's, or 0666 less the umask.
    struct stat st {};
    mode_t mode;
    if (::stat(target.c_str(), &st) == 0) {
      mode = st.st_mode & 07777;
    } else {
      const mode_t mask = ::umask(0);
      ::umask(mask);
      mode = 0666 & ~mask;
    }
    ::fchmod(fd, mode);
    file_ = fdopen(fd, "wb");
    if (!file_) {
      ::close(fd);
      std::remove(path_.c_str());
      throw OutputError(target, "cannot open the temporary file");
    }
    std::setvbuf(file_, nullptr, _IOFBF, 1 << 20);
  }
  TempFile(const TempFile&) = delete;
  TempFile& operator=(const TempFile&) = delete;
  ~TempFile() {
    if (file_) std::fclose(file_);
    if (!committed_) std::remove(path_.c_str());
  }

  void write(const void* data, std::size_t n) {
    if (n && std::fwrite(data, 1, n, file_) != n) fail();
  }
  void write(std::string_view s) { write(s.data(), s.size()); }

  void commit() {
    if (std::fflush(file_) != 0 || fsync(fileno(file_)) != 0) fail();
    const int rc = std::fclose(file_);
    file_ = nullptr;
    if (rc != 0) fail();
    if (std::rename(path_.c_str(), target_.c_str()) != 0) fail();
    committed_ = true;
  }

 private:
  [[noreturn]] void fail() { throw OutputError(target_, std::string("write failed: ") + std::strerror(errno)); }
  std::filesystem::path target_;
  std::string path_;
  std::FILE* file_ = nullptr;
  bool committed_ = false;
};

/// Shortest text that reads back as the same double.
void append_number(std::string& out, double v) {
  char buf[32];
  auto [ptr, ec] = std::to_chars(buf, buf + sizeof buf, v);
  out.append(buf, ptr);
}

void write_obj(TempFile& f, const TriangleMesh& m, const FaceData* fd) {
  std::string s = "# octomesh\n";
  for (std::size_t v = 0; v < m.vertex_count(); ++v) {
    s += 'v';
    for (int a = 0; a < 3; ++a) {
      s += ' ';
      append_number(s, m.xyz[3 * v + a]);
    }
    s += '\n';
    if (s.size() > (1 << 20)) f.write(s), s.clear();
  }
  const bool groups = fd && !fd->group.empty();
  for (std::size_t t = 0; t < m.triangle_count(); ++t) {
    if (groups && (t == 0 || fd->group[t] != fd->group[t - 1])) {
      std::string name = fd->group[t] < fd->group_names.size() ? fd->group_names[fd->group[t]] : std::to_string(fd->group[t]);
      for (char& c : name)
        if (std::isspace(static_cast<unsigned char>(c))) c = '_';
      (s += "g ") += name.empty() ? std::string("_") : name;
      s += '\n';
    }
    s += 'f';
    for (int k = 0; k < 3; ++k) (s += ' ') += std::to_string(m.tri[3 * t + k] + 1);
    s += '\n';
    if (s.size() > (1 << 20)) f.write(s), s.clear();
  }
  f.write(s);
}

void write_off(TempFile& f, const TriangleMesh& m) {
  std::string s = "OFF\n" + std::to_string(m.vertex_count()) + " " + std::to_string(m.triangle_count()) + " 0\n";
  for (std::size_t v = 0; v < m.vertex_count(); ++v) {
    for (int a = 0; a < 3; ++a) {
      if (a) s += ' ';
      append_number(s, m.xyz[3 * v + a]);
    }
    s += '\n';
    if (s.size() > (1 << 20)) f.write(s), s.clear();
  }
  for (std::size_t t = 0; t < m.triangle_count(); ++t) {
    s += "3";
    for (int k = 0; k < 3; ++k) (s += ' ') += std::to_string(m.tri[3 * t + k]);
    s += '\n';
    if (s.size() > (1 << 20)) f.write(s), s.clear();
  }
  f.write(s);
}

void write_ply(TempFile& f, const TriangleMesh& m, const FaceData* fd) {
  static_assert(std::endian::native == std::endian::little, "binary writers assume a little-endian host");
  f.write("ply\nformat binary_little_endian 1.0\ncomment octomesh\nelement vertex " + std::to_string(m.vertex_count()) +
          "\nproperty double x\nproperty double y\nproperty double z\nelement face " +
          std::to_string(m.triangle_count()) + "\nproperty list uchar uint vertex_indices\n");
  const std::size_t columns = fd ? fd->properties.size() : 0;
  for (std::size_t c = 0; c < columns; ++c) f.write("property int " + fd->properties[c].first + "\n");
  f.write("end_header\n");
  // Doubles, as computed: rounded to floats, nearly flat neighbours can fold over each
  // other (adaptive DC's intersection-free pinion at N = 1024 had 5,795 pairs in floats).
  f.write(m.xyz.data(), m.xyz.size() * sizeof(double));
  std::vector<char> buf;
  buf.reserve((13 + 4 * columns) * m.triangle_count());
  for (std::size_t t = 0; t < m.triangle_count(); ++t) {
    buf.push_back(3);
    const char* p = reinterpret_cast<const char*>(&m.tri[3 * t]);
    buf.insert(buf.end(), p, p + 12);
    for (std::size_t c = 0; c < columns; ++c) {
      const char* v = reinterpret_cast<const char*>(&fd->properties[c].second[t]);
      buf.insert(buf.end(), v, v + 4);
    }
  }
  f.write(buf.data(), buf.size());
}

void write_stl(TempFile& f, const TriangleMesh& m) {
  char header[80] = {};
  std::snprintf(header, sizeof header, "octomesh binary STL");  // never starts with "solid"
  f.write(header, 80);
  const auto n = static_cast<std::uint32_t>(m.triangle_count());
  f.write(&n, 4);
  std::vector<char> buf(50 * static_cast<std::size_t>(n));
  for (std::size_t t = 0; t < n; ++t) {
    float rec[12];
    const double* p[3] = {&m.xyz[3 * m.tri[3 * t]], &m.xyz[3 * m.tri[3 * t + 1]], &m.xyz[3 * m.tri[3 * t + 2]]};
    const double u[3] = {p[1][0] - p[0][0], p[1][1] - p[0][1], p[1][2] - p[0][2]};
    const double w[3] = {p[2][0] - p[0][0], p[2][1] - p[0][1], p[2][2] - p[0][2]};
    double nrm[3] = {u[1] * w[2] - u[2] * w[1], u[2] * w[0] - u[0] * w[2], u[0] * w[1] - u[1] * w[0]};
    const double len = std::sqrt(nrm[0] * nrm[0] + nrm[1] * nrm[1] + nrm[2] * nrm[2]);
    for (int a = 0; a < 3; ++a) rec[a] = len > 0 ? static_cast<float>(nrm[a] / len) : 0.f;
    for (int v = 0; v < 3; ++v)
      for (int a = 0; a < 3; ++a) rec[3 + 3 * v + a] = static_cast<float>(p[v][a]);
    std::memcpy(&buf[50 * t], rec, 48);
  }
  f.write(buf.data(), buf.size());
}

}  // namespace

void write_mesh(const std::filesystem::path& path, const TriangleMesh& mesh, const FaceData* faces) {
  MeshFormat format;
  try {
    format = format_of(path);
  } catch (const InputError&) {
    throw OutputError(path, "unknown output format (use .obj, .ply, .stl or .off)");
  }
  if (faces) {
    for (const auto& [name, column] : faces->properties)
      if (column.size() != mesh.triangle_count() || name.empty() || name.find_first_of(" \t\n") != std::string::npos)
        throw OutputError(path, "face property '" + name + "' is not one value per triangle with a one-word name");
    if (!faces->group.empty() && faces->group.size() != mesh.triangle_count())
      throw OutputError(path, "the face groups are not one per triangle");
  }
  TempFile f(path);
  switch (format) {
    case MeshFormat::obj: write_obj(f, mesh, faces); break;
    case MeshFormat::off: write_off(f, mesh); break;
    case MeshFormat::ply: write_ply(f, mesh, faces); break;
    case MeshFormat::stl: write_stl(f, mesh); break;
  }
  f.commit();
}

void write_file(const std::filesystem::path& path, std::string_view contents) { write_file(path, {}, contents); }

void write_file(const std::filesystem::path& path, std::string_view head, std::string_view contents) {
  TempFile f(path);
  f.write(head);
  f.write(contents);
  f.commit();
}

}  // namespace octomesh
