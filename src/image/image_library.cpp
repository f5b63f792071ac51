#include "image/image_library.h"

#include <dlfcn.h>
#include <pthread.h>
#include <sched.h>
#include <unistd.h>

#include <condition_variable>
#include <mutex>
#include <string>
#include <thread>

#include "core/error.h"
#include "image/codec.h"

namespace caustica {
namespace {

struct Loaded {
  const ImageCodec* codec = nullptr;
  std::string error;  ///< why there is no codec
};

/// The module's path: beside the running program (build/bin, where the build puts both).
std::string modulePath() {
  std::string self(4096, '\0');
  const ssize_t n = readlink("/proc/self/exe", self.data(), self.size() - 1);
  if (n <= 0) return "caustica-oiio.so";
  self.resize(size_t(n));
  return self.substr(0, self.rfind('/') + 1) + "caustica-oiio.so";
}

Loaded load(bool idle) {
  if (idle) {
    // SCHED_IDLE: this thread runs only where a core has nothing else to run.
    sched_param none{};
    pthread_setschedparam(pthread_self(), SCHED_IDLE, &none);
  }
  const std::string path = modulePath();
  // Local: the module's 261 libraries stay out of the program's own symbol lookups.
  void* handle = dlopen(path.c_str(), RTLD_NOW | RTLD_LOCAL);
  if (!handle) {
    const char* why = dlerror();
    return {nullptr, "the image codec module " + path + " cannot be loaded (" +
                         (why ? why : "unknown reason") +
                         "); it is built beside the program (target caustica_oiio)"};
  }
  using Entry = const ImageCodec* (*)();
  auto entry = reinterpret_cast<Entry>(dlsym(handle, "caustica_image_codec"));
  if (!entry) return {nullptr, path + " is not caustica's image codec module"};
  return {entry(), {}};
}

/// The one load, started once by whichever asks first: ahead on a thread of its own, or in the
/// first caller's thread. A caller that finds the load ahead still running raises it to normal
/// priority and waits. Never unloaded; at exit, the thread is joined.
class CodecLoad {
 public:
  ~CodecLoad() {
    if (thread_.joinable()) thread_.join();
  }

  void startAhead() {
    std::lock_guard<std::mutex> lock(m_);
    if (started_) return;
    started_ = true;
    thread_ = std::thread([this] {
      Loaded loaded = load(true);
      std::lock_guard<std::mutex> done(m_);
      loaded_ = std::move(loaded);
      done_ = true;
      cv_.notify_all();
    });
  }

  const Loaded& get() {
    std::unique_lock<std::mutex> lock(m_);
    if (!started_) {
      started_ = true;
      lock.unlock();
      Loaded loaded = load(false);
      lock.lock();
      loaded_ = std::move(loaded);
      done_ = true;
      cv_.notify_all();
    } else if (!done_ && thread_.joinable()) {
      // The thread is alive until it sets done_ under this lock.
      sched_param normal{};
      pthread_setschedparam(thread_.native_handle(), SCHED_OTHER, &normal);
    }
    cv_.wait(lock, [&] { return done_; });
    return loaded_;
  }

 private:
  std::mutex m_;
  std::condition_variable cv_;
  bool started_ = false, done_ = false;
  Loaded loaded_;
  std::thread thread_;
};

CodecLoad& codecLoad() {
  static CodecLoad load;
  return load;
}

}  // namespace

void loadImageCodecAhead() {
  const std::string path = modulePath();
  if (access(path.c_str(), R_OK) != 0)
    throw IoError("the image codec module " + path +
                  " is missing; it is built beside the program (target caustica_oiio)");
  codecLoad().startAhead();
}

const ImageCodec& imageCodec() {
  const Loaded& loaded = codecLoad().get();
  if (!loaded.codec) throw IoError(loaded.error);
  return *loaded.codec;
}

}  // namespace caustica
