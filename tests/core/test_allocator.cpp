// The process heap keeps freed large blocks (core/allocator.h).
#include <gtest/gtest.h>

#include <cstdlib>

#include "core/allocator.h"

#if defined(__GLIBC__)
#include <malloc.h>

namespace {

/// A block of `bytes` that the compiler may not leave out, touched so that it is real memory.
void* held(size_t bytes) {
  void* p = std::malloc(bytes);
  EXPECT_NE(p, nullptr);
  static_cast<volatile char*>(p)[bytes / 2] = 1;
  asm volatile("" : : "r"(p) : "memory");
  return p;
}

}  // namespace

TEST(Allocator, FreedLargeBlocksStayForTheNextOne) {
  constexpr size_t kBlock = size_t(64) << 20;
  // glibc's default: a block this large is mapped for itself and unmapped when freed.
  void* p = held(kBlock);
  EXPECT_GE(mallinfo2().hblkhd, kBlock);
  std::free(p);
  caustica::keepFreedMemory();
  const size_t mapped = mallinfo2().hblkhd;
  p = held(kBlock);
  EXPECT_EQ(mallinfo2().hblkhd, mapped) << "served from the heap, not mapped for itself";
  std::free(p);
  EXPECT_GE(mallinfo2().fordblks, kBlock) << "kept in the heap once freed, not handed back";
}
#endif
