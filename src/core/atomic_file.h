// Writes a file all at once or not at all: data goes to a temporary file beside the target,
// is flushed, and is renamed over the target only when complete.
#pragma once

#include <functional>
#include <ostream>
#include <string>

namespace caustica {

/// Calls `write` with a stream to a temporary file, then renames it to `path`. On any failure
/// (the callback throws, the disk is full, the folder is unwritable) the temporary file is
/// removed, `path` is left as it was, and IoError is thrown naming the path.
void writeFileAtomically(const std::string& path, const std::function<void(std::ostream&)>& write);

/// Makes `path` a usable output folder (creating it and its parents), or throws IoError.
void ensureDirectory(const std::string& path);

/// A temporary path beside `path` for writers that need a file name (OpenImageIO).
std::string temporarySibling(const std::string& path);

/// Renames `tmp` over `path`, or removes `tmp` and throws IoError.
void commitTemporary(const std::string& tmp, const std::string& path);

}  // namespace caustica
