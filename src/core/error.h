// Error types and the always-on invariant check. The CLI maps each type to an exit code:
// InputError -> 2 (bad input), IoError -> 3 (I/O failure), anything else -> 1 (internal error).
#pragma once

#include <sstream>
#include <stdexcept>
#include <string>

namespace caustica {

/// Bad user input: the message names the file, the field, the value and what is allowed.
class InputError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// A file could not be read or written (missing, unwritable, disk full).
class IoError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// A broken internal invariant (a bug in caustica, never the user's fault).
class InternalError : public std::logic_error {
 public:
  using std::logic_error::logic_error;
};

namespace detail {
[[noreturn]] inline void failCheck(const char* cond, const char* file, int line,
                                   const std::string& msg) {
  std::ostringstream os;
  os << file << ":" << line << ": internal check failed: " << cond;
  if (!msg.empty()) os << " (" << msg << ")";
  throw InternalError(os.str());
}
}  // namespace detail

}  // namespace caustica

/// Always-on invariant check that throws InternalError with file:line.
#define CAUSTICA_CHECK(cond, msg)                                                 \
  do {                                                                            \
    if (!(cond)) ::caustica::detail::failCheck(#cond, __FILE__, __LINE__, (msg)); \
  } while (0)
