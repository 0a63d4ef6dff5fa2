// Timing and peak memory for the bench programs, which print them as JSON.
#pragma once

#include <sys/resource.h>

#include <chrono>

namespace octomesh::bench {

/// Seconds since the previous lap (or construction).
class Lap {
 public:
  double operator()() {
    const auto now = std::chrono::steady_clock::now();
    const double s = std::chrono::duration<double>(now - last_).count();
    last_ = now;
    return s;
  }

 private:
  std::chrono::steady_clock::time_point last_ = std::chrono::steady_clock::now();
};

/// The process's peak resident set, MB (ru_maxrss is in KiB on Linux).
inline double peak_memory_mb() {
  rusage ru{};
  getrusage(RUSAGE_SELF, &ru);
  return static_cast<double>(ru.ru_maxrss) / 1024.0;
}

}  // namespace octomesh::bench
