#include "core/atomic_file.h"

#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "core/error.h"

namespace fs = std::filesystem;

namespace caustica {
namespace {

// A fixed table (no allocation) that a signal handler can walk.
constexpr int kSlots = 64;
constexpr size_t kPathMax = 4096;
struct Slot {
  std::atomic<bool> used{false};
  char path[kPathMax];
};
Slot g_slots[kSlots];
std::atomic<bool> g_claim[kSlots];

int registerTemporary(const std::string& p) {
  if (p.size() >= kPathMax) return -1;
  for (int i = 0; i < kSlots; ++i) {
    bool expected = false;
    if (g_claim[i].compare_exchange_strong(expected, true)) {
      std::memcpy(g_slots[i].path, p.c_str(), p.size() + 1);
      g_slots[i].used.store(true, std::memory_order_release);
      return i;
    }
  }
  return -1;  // more than kSlots writes at once: still correct, just not removed on interrupt
}

void releaseTemporary(int slot) {
  if (slot < 0) return;
  g_slots[slot].used.store(false, std::memory_order_release);
  g_claim[slot].store(false, std::memory_order_release);
}

}  // namespace

void removeTemporariesNow() noexcept {
  for (Slot& s : g_slots)
    if (s.used.load(std::memory_order_acquire)) ::unlink(s.path);
}

TemporaryFile::TemporaryFile(const std::string& target) : target_(target) {
  static std::atomic<unsigned> counter{0};
  fs::path p(target);
  path_ = (p.parent_path() / (".tmp-" + std::to_string(::getpid()) + "-" +
                              std::to_string(counter++) + "-" + p.filename().string()))
              .string();
  slot_ = registerTemporary(path_);
}

TemporaryFile::~TemporaryFile() {
  if (!committed_) {
    std::error_code ec;
    fs::remove(path_, ec);
  }
  releaseTemporary(slot_);
}

void TemporaryFile::commit() {
  std::error_code ec;
  fs::rename(path_, target_, ec);
  if (ec) throw IoError(target_ + ": cannot write (rename failed: " + ec.message() + ")");
  committed_ = true;
}

void writeFileAtomically(const std::string& path, const std::function<void(std::ostream&)>& write) {
  TemporaryFile tmp(path);
  {
    std::ofstream out(tmp.path(), std::ios::binary | std::ios::trunc);
    if (!out) throw IoError(path + ": cannot open for writing (" + std::strerror(errno) + ")");
    write(out);
    out.flush();
    if (!out) throw IoError(path + ": write failed (disk full or I/O error)");
    out.close();
    if (out.fail()) throw IoError(path + ": write failed on close (disk full or I/O error)");
  }
  tmp.commit();
}

void ensureDirectory(const std::string& path) {
  std::error_code ec;
  fs::create_directories(path, ec);
  if (ec || !fs::is_directory(path))
    throw IoError(path + ": cannot create output folder (" +
                  (ec ? ec.message() : std::string("not a folder")) + ")");
  if (::access(path.c_str(), W_OK) != 0) throw IoError(path + ": output folder is not writable");
}

std::string readFileBytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

}  // namespace caustica
