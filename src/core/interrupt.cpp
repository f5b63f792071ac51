#include "core/interrupt.h"

#include <unistd.h>

#include <csignal>

#include "core/atomic_file.h"

namespace caustica {
namespace {

extern "C" void onInterrupt(int sig) {
  removeTemporariesNow();
  const char msg[] = "\ninterrupted: stopped, no partial file left\n";
  [[maybe_unused]] ssize_t n = ::write(STDERR_FILENO, msg, sizeof msg - 1);
  ::_exit(128 + sig);
}

}  // namespace

void installInterruptHandlers() {
  struct sigaction sa {};
  sa.sa_handler = onInterrupt;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
  std::signal(SIGXFSZ, SIG_IGN);
}

}  // namespace caustica
