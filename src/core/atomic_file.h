// Writes a file all at once or not at all: data goes to a temporary file beside the target,
// is flushed, and is renamed over the target only when complete. Temporary files in progress
// are registered, so an interrupt (see interrupt.h) can remove them before the process exits.
#pragma once

#include <functional>
#include <ostream>
#include <string>

namespace caustica {

/// A registered temporary file beside `target`, keeping its extension (image writers choose
/// the format from it). Removed on destruction unless committed.
class TemporaryFile {
 public:
  explicit TemporaryFile(const std::string& target);
  ~TemporaryFile();
  TemporaryFile(const TemporaryFile&) = delete;
  TemporaryFile& operator=(const TemporaryFile&) = delete;

  const std::string& path() const { return path_; }
  /// Renames the temporary file over the target, or throws IoError (the temporary is removed).
  void commit();

 private:
  std::string path_, target_;
  int slot_ = -1;
  bool committed_ = false;
};

/// Calls `write` with a stream to a temporary file, then renames it to `path`. On any failure
/// (the callback throws, the disk is full, the folder is unwritable) the temporary file is
/// removed, `path` is left as it was, and IoError is thrown naming the path.
void writeFileAtomically(const std::string& path, const std::function<void(std::ostream&)>& write);

/// Makes `path` a usable output folder (creating it and its parents), or throws IoError.
void ensureDirectory(const std::string& path);

/// The whole file as bytes; empty when it cannot be read.
std::string readFileBytes(const std::string& path);

/// Removes every registered temporary file. Async-signal-safe (unlink only).
void removeTemporariesNow() noexcept;

}  // namespace caustica
