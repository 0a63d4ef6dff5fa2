// Modules loaded on first use (cad/ and vdb/ keep OpenCASCADE and OpenVDB in shared
// modules, so runs that need neither do not load them).
#pragma once

#include <dlfcn.h>

#include <cstdlib>
#include <string>

namespace octomesh::detail {

/// The symbol `name` of the module the environment variable `env` names, or else of
/// `built` (the file the build made); null with `error` set where the file cannot be
/// loaded or lacks the symbol. The module stays loaded.
inline void* module_symbol(const char* env, const std::string& built, const char* name, std::string& error) {
  const char* chosen = std::getenv(env);
  const std::string file = chosen && *chosen ? chosen : built;
  void* handle = dlopen(file.c_str(), RTLD_NOW | RTLD_LOCAL);
  if (!handle) {
    const char* e = dlerror();
    error = "cannot load " + file + (e ? std::string(": ") + e : std::string());
    return nullptr;
  }
  void* symbol = dlsym(handle, name);
  if (!symbol) error = file + " has no " + name;
  return symbol;
}

}  // namespace octomesh::detail
