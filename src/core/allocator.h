// The process's heap: freed blocks kept for reuse instead of handed back to the system.
#pragma once

namespace caustica {

/// Sets glibc's allocator to serve blocks up to 256 MiB from its heaps and to keep up to 1 GiB
/// of freed memory at a heap's top. By default every freed block over its (adaptive) mmap
/// threshold, and every heap top past twice that, goes back to the system, and the next block
/// of that size is fresh pages, each a page fault and a zeroing: the solver's buffers of one
/// pyramid level, its per-level problems and the tracer's images met that on every level and
/// every stage (the single star at 256², 2 vCPU AMD EPYC: solve 3.9 -> 3.1 s, the whole
/// design 11.3 -> 9.5-10.0 s, the same peak memory; docs/benchmarks.md). No effect off glibc.
void keepFreedMemory();

}  // namespace caustica
