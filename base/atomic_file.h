// The one way this project writes a file: through a temporary next to it
// (PATH.tmp), renamed into place once complete, so that an interrupted run
// never leaves a half-written file under the final name; and never over one
// of the run's own inputs.
#pragma once

#include <functional>
#include <istream>
#include <ostream>
#include <string>
#include <vector>

namespace colmap_lidar {

// Throws std::runtime_error naming both paths if `output_path` is one of
// `input_paths` (the same file, through any spelling or link). Paths that
// do not exist yet are compared as spelled, made absolute.
void CheckNotAnInput(const std::string& output_path, const std::vector<std::string>& input_paths);

// Throws std::runtime_error "PATH: exists and is not WHAT ...; it is kept"
// when a non-empty file at `path` is not one `is_ours` recognises (reading
// it from the start) as an earlier output of the same kind: a run replaces
// what a run made, never another file the user named by mistake. An absent
// or empty file passes.
void CheckReplaceable(const std::string& path, const std::string& what,
                      const std::function<bool(std::istream&)>& is_ours);

// Throws std::runtime_error "PATH: cannot write WHAT (why)" unless a file
// can be written at `path` now: not a folder, its parent folder created (or
// there), PATH.tmp creatable (and removed again). For the outputs of a long
// computation, checked before it starts.
void CheckCanWrite(const std::string& path, const std::string& what);

// Writes PATH.tmp with `write_body`, then renames it onto `path`; creates
// the parent folder. On failure the temporary is removed and
// std::runtime_error says "PATH: cannot write WHAT" (and why, where known).
// `input_paths`: CheckNotAnInput first.
void WriteFileAtomically(const std::string& path, const std::string& what,
                         const std::function<void(std::ostream&)>& write_body,
                         const std::vector<std::string>& input_paths = {});

}  // namespace colmap_lidar
