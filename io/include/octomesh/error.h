// The one error type of the octomesh libraries. Every failure a caller can act on is an
// octomesh::Error with a kind; the command line turns the kind into its exit code (in one
// place, exit_code below) and the Python package into its exception class.
#pragma once

#include <cstddef>
#include <filesystem>
#include <stdexcept>
#include <string>

namespace octomesh {

enum class ErrorKind {
  invalid_input,    ///< the input file or mesh is unreadable or not a valid model
  invalid_options,  ///< an option is out of range, not finite, or contradicts another
  output,           ///< an output cannot be written (the target is left as it was)
  resource_limit,   ///< the run would need more memory than its limit
  cancelled,        ///< the caller cancelled the run (RunHooks, Ctrl-C)
  internal,         ///< a library failed (Embree, OpenVDB) or a bug
};

class Error : public std::runtime_error {
 public:
  /// `file` and `line` (1-based, 0: none) name where the problem is, when known; the
  /// message is prefixed with them ("part.stl:12: ...").
  Error(ErrorKind kind, const std::string& what, const std::filesystem::path& file = {}, std::size_t line = 0)
      : std::runtime_error(prefix(file, line) + what), kind_(kind), file_(file), line_(line) {}
  ErrorKind kind() const { return kind_; }
  const std::filesystem::path& file() const { return file_; }
  std::size_t line() const { return line_; }

 private:
  static std::string prefix(const std::filesystem::path& file, std::size_t line) {
    std::string p;
    if (file.empty()) return p;
    p = file.string();
    if (line) p.append(":").append(std::to_string(line));
    return p.append(": ");
  }
  ErrorKind kind_;
  std::filesystem::path file_;
  std::size_t line_;
};

/// The command line's exit code for an error kind: 1 invalid options (usage), 2 invalid
/// input, 3 output not written, 5 resource limit or internal error, 130 cancelled (as a
/// shell reports a process stopped by SIGINT). 0 is success and 4 a failed --require.
inline int exit_code(ErrorKind kind) {
  switch (kind) {
    case ErrorKind::invalid_options: return 1;
    case ErrorKind::invalid_input: return 2;
    case ErrorKind::output: return 3;
    case ErrorKind::resource_limit: return 5;
    case ErrorKind::cancelled: return 130;
    case ErrorKind::internal: return 5;
  }
  return 5;
}

/// The kind's name, for messages and JSON events.
inline const char* kind_name(ErrorKind kind) {
  switch (kind) {
    case ErrorKind::invalid_input: return "invalid input";
    case ErrorKind::invalid_options: return "invalid options";
    case ErrorKind::output: return "output";
    case ErrorKind::resource_limit: return "resource limit";
    case ErrorKind::cancelled: return "cancelled";
    case ErrorKind::internal: return "internal";
  }
  return "internal";
}

}  // namespace octomesh
