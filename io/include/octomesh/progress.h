// How long loops report progress and learn that their run was cancelled (an injected
// interrupter, as OpenVDB's tools take one).
#pragma once

#include <cstddef>
#include <functional>

namespace octomesh {

/// Called by a long loop as its work completes: `done` of `total` units (from any worker
/// thread; the callee serialises). It throws Error(ErrorKind::cancelled) to stop the loop,
/// which then unwinds (TBB passes the exception to the loop's caller). Empty: nothing.
using Tick = std::function<void(std::size_t done, std::size_t total)>;

}  // namespace octomesh
