// libFuzzer target: the scene parser on arbitrary bytes. Only InputError may come out.
#include <cstddef>
#include <cstdint>
#include <string>

#include "core/error.h"
#include "scene/scene.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  try {
    caustica::parseScene(std::string(reinterpret_cast<const char*>(data), size), "fuzz.json",
                         "/tmp");
  } catch (const caustica::InputError&) {
  }
  return 0;
}
