// Which clips are validation: held out by subject or style, never by file, so that the
// validation figures say how the model does on people and styles it never saw. A clip is
// held out when its name (the path `retarget` was given, e.g. "hdm05/dg/HDM_dg_...amc")
// contains one of the patterns. The defaults give every collection validation minutes:
//   bandai   the "masculine" style (all its actions)          "_masculine_"
//   cmu_asf  subject 02's walk, run and wash takes              "02/02_02.", "02/02_03.",
//   "02/02_10." hdm05    actor dg                                           "hdm05/dg/" daz
//   subjects 09 and 14 of the extra set                "extra/09/", "extra/14/" salsa    takes
//   24-30                                        "salsa/24." ... "salsa/30." indian   takes 08 and
//   15                                    "indian/08.", "indian/15." cmu131   the hop (131_03)
//   "131_03" aistpp   dancers 08, 17 and 23                              "_cAll_d08_", ...
#pragma once

#include <string>
#include <vector>

namespace fisherposer {

const std::vector<std::string>& DefaultHoldoutPatterns();
bool IsHeldOut(const std::string& clip_name, const std::vector<std::string>& patterns);

// The collection a cache file holds: its file name without folder and extension
// ("build/data/bandai.fpmc" -> "bandai").
std::string CollectionName(const std::string& cache_path);

}  // namespace fisherposer
