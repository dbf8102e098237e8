// What this machine's CPU reports in /proc/cpuinfo (first processor): its flags, vendor and
// family, and its clock. Read once per process; empty where /proc/cpuinfo is missing.
#pragma once

#include <string>

namespace fisherposer {

struct CpuFeatures {
  std::string flags;   // the "flags" line's value, padded with a space on each side
  std::string vendor;  // e.g. "AuthenticAMD", "GenuineIntel"
  int family = 0;      // "cpu family" (AMD Zen 4: 25, Zen 5: 26)
  // cpufreq's cpuinfo_max_freq where the kernel exposes it, else the highest "cpu MHz" of any
  // processor (a current clock, so it can miss turbo); 0 if neither is there.
  double max_mhz = 0;
  bool Has(const std::string& flag) const;  // e.g. Has("avx512f")
};

const CpuFeatures& ThisCpu();

}  // namespace fisherposer
