#include "model/cpu_features.h"

#include <algorithm>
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
    bool first = true;  // flags, vendor and family from the first processor's block
    while (std::getline(cpuinfo, line)) {
      if (line.empty()) {
        first = false;
        continue;
      }
      const auto colon = line.find(':');
      if (colon == std::string::npos) continue;
      const auto start = line.find_first_not_of(" \t", colon + 1);
      const std::string value = start == std::string::npos ? "" : line.substr(start);
      if (line.rfind("cpu MHz", 0) == 0) c.max_mhz = std::max(c.max_mhz, std::atof(value.c_str()));
      if (!first) continue;
      if (line.rfind("flags", 0) == 0) c.flags = " " + value + " ";
      if (line.rfind("vendor_id", 0) == 0) c.vendor = value;
      if (line.rfind("cpu family", 0) == 0) c.family = std::atoi(value.c_str());
    }
    std::ifstream max_freq("/sys/devices/system/cpu/cpu0/cpufreq/cpuinfo_max_freq");
    double khz = 0;
    if (max_freq >> khz && khz > 0) c.max_mhz = khz / 1000.0;
    return c;
  }();
  return cpu;
}

}  // namespace fisherposer
