// LibTorch thread settings, chosen once per process (intra-op threads for the math,
// a single inter-op thread: our callers parallelise across sessions themselves).
#pragma once

#include <string>

namespace fisherposer {

// threads <= 0 means "one per hardware core". Safe to call once, before any Torch work.
void ConfigureTorchThreads(int threads);
// e.g. "intra-op 2, inter-op 1, BLAS: OpenBLAS".
std::string DescribeTorchThreads();

}  // namespace fisherposer
