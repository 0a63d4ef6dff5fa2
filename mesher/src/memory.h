// The memory budget of a run: what the machine allows, and what a run will need,
// predicted from the surface before any large allocation.
#pragma once

#include <cstddef>
#include <stdexcept>
#include <string>

namespace octomesh::detail {

/// Physical memory, or the cgroup's limit when that is lower (bytes).
std::size_t available_memory();

/// Resident memory of this process now (bytes).
std::size_t resident_memory();

/// The peak resident memory of this process image (bytes).
std::size_t peak_memory();

/// Bytes per crossing measured on fandisk at N = 1024: sampling holds about 36 while it
/// runs (most of it the Hermite data it keeps); beyond that, adaptive DC's octree and mesh
/// take 15 (its cells come per slab) and DMC's 85. The constants add a margin.
inline constexpr double sampling_bytes_per_crossing = 40;
inline constexpr double dc_bytes_per_crossing = 40;
inline constexpr double dmc_bytes_per_crossing = 180;
/// A level set's band (--vdb): per crossing, about (2 band + 1) voxels of 4 bytes plus
/// the tree, measured ~60 at band 3; scaled with the band.
inline double level_set_bytes_per_crossing(double band) { return 10 * (2 * band + 1); }

/// Throws Error(resource_limit) when `resident_memory() + need` exceeds `limit`; `what`
/// says what the bytes are for.
void check_memory(std::size_t limit, double need, const std::string& what);

}  // namespace octomesh::detail
