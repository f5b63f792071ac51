#include "core/atomic_file.h"

#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>

#include "core/error.h"

namespace fs = std::filesystem;

namespace caustica {

std::string temporarySibling(const std::string& path) {
  static std::atomic<unsigned> counter{0};
  fs::path p(path);
  // The name keeps the target's extension: image writers choose the format from it.
  std::string name = ".tmp-" + std::to_string(::getpid()) + "-" + std::to_string(counter++) + "-" +
                     p.filename().string();
  return (p.parent_path() / name).string();
}

void commitTemporary(const std::string& tmp, const std::string& path) {
  std::error_code ec;
  fs::rename(tmp, path, ec);
  if (ec) {
    fs::remove(tmp, ec);
    throw IoError(path + ": cannot write (rename failed: " + ec.message() + ")");
  }
}

void writeFileAtomically(const std::string& path,
                         const std::function<void(std::ostream&)>& write) {
  const std::string tmp = temporarySibling(path);
  try {
    {
      std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
      if (!out) throw IoError(path + ": cannot open for writing (" + std::strerror(errno) + ")");
      write(out);
      out.flush();
      if (!out) throw IoError(path + ": write failed (disk full or I/O error)");
      out.close();
      if (out.fail()) throw IoError(path + ": write failed on close (disk full or I/O error)");
    }
    commitTemporary(tmp, path);
  } catch (...) {
    std::error_code ec;
    fs::remove(tmp, ec);
    throw;
  }
}

void ensureDirectory(const std::string& path) {
  std::error_code ec;
  fs::create_directories(path, ec);
  if (ec || !fs::is_directory(path))
    throw IoError(path + ": cannot create output folder (" +
                  (ec ? ec.message() : std::string("not a folder")) + ")");
  if (::access(path.c_str(), W_OK) != 0)
    throw IoError(path + ": output folder is not writable");
}

}  // namespace caustica
