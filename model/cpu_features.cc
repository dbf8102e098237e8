#include "model/cpu_features.h"

#include <cstdlib>
#include <fstream>

namespace fisherposer {

bool CpuFeatures::Has(const std::string& flag) const {
  return !flag.empty() && flags.find(" " + flag + " ") != std::string::npos;
}

const CpuFeatures& ThisCpu() {
  static const CpuFeatures cpu = [] {
    CpuFeatures c;
    std::ifstream cpuinfo("/proc/cpuinfo");
    std::string line;
    while (std::getline(cpuinfo, line) && !line.empty()) {  // the first processor's block
      const auto colon = line.find(':');
      if (colon == std::string::npos) continue;
      const auto start = line.find_first_not_of(" \t", colon + 1);
      const std::string value = start == std::string::npos ? "" : line.substr(start);
      if (line.rfind("flags", 0) == 0) c.flags = " " + value + " ";
      if (line.rfind("vendor_id", 0) == 0) c.vendor = value;
      if (line.rfind("cpu family", 0) == 0) c.family = std::atoi(value.c_str());
    }
    return c;
  }();
  return cpu;
}

}  // namespace fisherposer
