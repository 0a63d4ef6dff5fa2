#include "memory.h"

#include "octomesh/error.h"

#include <unistd.h>

#include <cstdio>
#include <fstream>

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
