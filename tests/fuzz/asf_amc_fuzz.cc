// The ASF/AMC parser: the input is an ASF skeleton and an AMC motion separated by a NUL byte,
// parsed from memory (ParseAsfAmc, which LoadAsfAmc calls on the opened files);
// MotionFileError is the only way out.
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <sstream>
#include <string>

#include "model/asf_amc_loader.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const char* begin = reinterpret_cast<const char*>(data);
  const char* split = static_cast<const char*>(std::memchr(begin, 0, size));
  std::istringstream asf(std::string(begin, split ? split : begin + size));
  std::istringstream amc(split ? std::string(split + 1, begin + size) : std::string());
  try {
    fisherposer::ParseAsfAmc(asf, "<fuzz>.asf", amc, "<fuzz>.amc", 120.0);
  } catch (const fisherposer::MotionFileError&) {
  }
  return 0;
}
