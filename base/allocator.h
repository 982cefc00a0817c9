// How the programs ask the C library's allocator to behave on long runs.
#pragma once

namespace colmap_lidar {

// One malloc arena for every thread. glibc gives each thread that allocates
// an arena of its own (up to eight per core); memory freed into one arena is
// not reused by allocations from another, and ParallelFor starts new
// threads at every stage, so a long run holds freed memory of many arenas
// at once. On the 36-station loop the mapper's peak memory is 290 MB with
// one arena against 326 MB with glibc's default (docs/BENCHMARKS.md); glibc's
// per-thread caches keep the shared arena's lock off the hot path. Call
// before any thread starts; does nothing where the C library is not glibc.
void UseOneMallocArena();

}  // namespace colmap_lidar
