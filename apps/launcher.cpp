// `caustica`: starts the program proper (caustica-main, beside this file) with glibc's
// allocator asked to back its heaps with transparent huge pages (the glibc.malloc.hugetlb
// tunable, which glibc reads only from the environment at a process's start; where the system
// has huge pages off, it does nothing). A design touches its memory once, and every 4 KiB page
// of it costs a page fault: on the 2-vCPU bench machine the four patterns at 512² took 537k
// faults (42.4 s), with the tunable 66k (39.7 s); the single star at 256², 6.8 -> 6.6 s
// (docs/benchmarks.md). Everything else (arguments, environment, exit status) passes through.
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>

int main(int argc, char** argv) {
  (void)argc;
  // The directory this file is in, as the kernel names it.
  std::string self(4096, '\0');
  const ssize_t n = readlink("/proc/self/exe", self.data(), self.size() - 1);
  if (n <= 0) {
    std::fprintf(stderr, "caustica: cannot find its own file (/proc/self/exe): %s\n",
                 std::strerror(errno));
    return 127;
  }
  self.resize(size_t(n));
  const std::string core = self.substr(0, self.rfind('/') + 1) + "caustica-main";
  // Added to what the caller asked of glibc, unless the caller set the allocator's choice.
  const char* asked = std::getenv("GLIBC_TUNABLES");
  std::string tunables = asked ? asked : "";
  if (tunables.find("glibc.malloc.hugetlb") == std::string::npos) {
    if (!tunables.empty()) tunables += ':';
    tunables += "glibc.malloc.hugetlb=1";
    setenv("GLIBC_TUNABLES", tunables.c_str(), 1);
  }
  execv(core.c_str(), argv);
  std::fprintf(stderr, "caustica: cannot start %s: %s\n", core.c_str(), std::strerror(errno));
  return 127;
}
