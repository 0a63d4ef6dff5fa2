#include "memory.h"

#include "octomesh/error.h"

#include <sys/resource.h>
#include <unistd.h>

#include <cstdio>
#include <fstream>
#include <string>

namespace octomesh::detail {

std::size_t available_memory() {
  const long pages = sysconf(_SC_PHYS_PAGES), page = sysconf(_SC_PAGESIZE);
  std::size_t bytes = pages > 0 && page > 0 ? static_cast<std::size_t>(pages) * static_cast<std::size_t>(page) : 0;
  // cgroup v2 (containers): a number, or "max".
  std::ifstream cg("/sys/fs/cgroup/memory.max");
  unsigned long long limit = 0;
  if (cg >> limit && limit > 0 && (bytes == 0 || limit < bytes)) bytes = static_cast<std::size_t>(limit);
  return bytes;
}

std::size_t resident_memory() {
  std::ifstream statm("/proc/self/statm");
  unsigned long long size = 0, resident = 0;
  if (!(statm >> size >> resident)) return 0;
  return static_cast<std::size_t>(resident) * static_cast<std::size_t>(sysconf(_SC_PAGESIZE));
}

std::size_t peak_memory() {
  // VmHWM is this process image's own peak; getrusage's ru_maxrss starts at what the
  // parent held when it forked (a Python driver's 10-15 MB), kept across exec.
  std::ifstream status("/proc/self/status");
  std::string line;
  while (std::getline(status, line))
    if (line.rfind("VmHWM:", 0) == 0) return static_cast<std::size_t>(std::stoull(line.substr(6))) * 1024;
  rusage ru{};
  getrusage(RUSAGE_SELF, &ru);
  return static_cast<std::size_t>(ru.ru_maxrss) * 1024;  // KiB on Linux
}

void check_memory(std::size_t limit, double need, const std::string& what) {
  const double total = static_cast<double>(resident_memory()) + need;
  if (limit == 0 || total <= static_cast<double>(limit)) return;
  char buf[512];
  std::snprintf(buf, sizeof buf,
                "the run would need about %.3g GB (%s), more than the memory limit of %.3g GB; lower the "
                "resolution or raise --memory-limit",
                total / 1e9, what.c_str(), static_cast<double>(limit) / 1e9);
  throw Error(ErrorKind::resource_limit, buf);
}

}  // namespace octomesh::detail

namespace octomesh {
double resident_memory_mb() { return static_cast<double>(detail::resident_memory()) / 1048576.0; }
double peak_memory_mb() { return static_cast<double>(detail::peak_memory()) / 1048576.0; }
}  // namespace octomesh
