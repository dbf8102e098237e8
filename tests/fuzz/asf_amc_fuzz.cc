// The ASF/AMC loader: the input is an ASF skeleton and an AMC motion separated by a NUL byte,
// written to two temporary files (the loader reads paths); MotionFileError is the only way out.
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <string>

#include "model/asf_amc_loader.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const std::string dir = [] {
    char tmpl[] = "/tmp/fp-fuzz-asf-XXXXXX";
    return std::string(mkdtemp(tmpl));
  }();
  const char* begin = reinterpret_cast<const char*>(data);
  const char* split = static_cast<const char*>(std::memchr(begin, 0, size));
  const std::string asf(begin, split ? split : begin + size);
  const std::string amc = split ? std::string(split + 1, begin + size) : std::string();
  const std::string asf_path = dir + "/s.asf", amc_path = dir + "/s.amc";
  std::ofstream(asf_path, std::ios::binary | std::ios::trunc) << asf;
  std::ofstream(amc_path, std::ios::binary | std::ios::trunc) << amc;
  try {
    fisherposer::LoadAsfAmc(asf_path, amc_path, 120.0);
  } catch (const fisherposer::MotionFileError&) {
  }
  return 0;
}
