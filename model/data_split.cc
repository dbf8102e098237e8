#include "model/data_split.h"

#include <filesystem>

namespace fisherposer {

const std::vector<std::string>& DefaultHoldoutPatterns() {
  static const std::vector<std::string> patterns = {
      "_masculine_", "02/02_02.", "02/02_03.", "02/02_10.", "hdm05/dg/", "extra/09/", "extra/14/",
      "salsa/24.", "salsa/25.", "salsa/26.", "salsa/27.", "salsa/28.", "salsa/29.", "salsa/30.",
      "indian/08.", "indian/15.", "131_03",
      // AIST++: dancers 08, 17 and 23 (of 18), every genre they danced.
      "_cAll_d08_", "_cAll_d17_", "_cAll_d23_"};
  return patterns;
}

bool IsHeldOut(const std::string& name, const std::vector<std::string>& patterns) {
  for (const auto& p : patterns)
    if (!p.empty() && name.find(p) != std::string::npos) return true;
  return false;
}

std::string CollectionName(const std::string& cache_path) {
  return std::filesystem::path(cache_path).stem().string();
}

}  // namespace fisherposer
