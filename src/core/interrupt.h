// Clean stops on SIGINT and SIGTERM: the temporary files being written are removed and the
// process exits at once with 128 + the signal number (130, 143). Finished outputs are whole
// files (they were renamed into place), so nothing partial is left behind.
#pragma once

namespace caustica {

/// Installs the handlers; also ignores SIGXFSZ so that a file-size limit (a full disk's
/// stand-in) makes writes fail with an error instead of killing the process.
void installInterruptHandlers();

}  // namespace caustica
