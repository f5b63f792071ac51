// Shared by the file-reading fuzz targets: the first byte picks the file type, the rest is the
// file's content, written to a private temporary file.
#pragma once

#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <string>
#include <vector>

inline std::string fuzzFile(const uint8_t* data, size_t size,
                            const std::vector<std::string>& exts) {
  const std::string ext = size ? exts[data[0] % exts.size()] : exts[0];
  const std::string path = "/tmp/caustica-fuzz-" + std::to_string(::getpid()) + ext;
  FILE* f = std::fopen(path.c_str(), "wb");
  if (size > 1) std::fwrite(data + 1, 1, size - 1, f);
  std::fclose(f);
  return path;
}
