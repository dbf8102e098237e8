// The BVH parser on arbitrary text; MotionFileError is the only way out.
#include <cstddef>
#include <cstdint>
#include <string>

#include "model/bvh_loader.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  try {
    fisherposer::ParseBvh(std::string(reinterpret_cast<const char*>(data), size), "<fuzz>");
  } catch (const fisherposer::MotionFileError&) {
  }
  return 0;
}
