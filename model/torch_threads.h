// CPU thread settings, chosen once per process.
//
// Measured on the 2-core CI machine (bench-model, full model, W = 40): LibTorch's intra-op
// pool and OpenBLAS's own pthreads oversubscribe the cores when both use 2 threads (batch 32:
// 277 ms per step against 82 ms). The fastest setting there is one intra-op thread with the
// BLAS threads doing the parallel work, so `threads` sets OpenBLAS's thread count and LibTorch
// runs its own operators on the calling thread. Callers parallelise across sessions and
// batches themselves.
#pragma once

#include <string>

namespace fisherposer {

// threads <= 0 means "one per hardware core". Call once, before any Torch work.
void ConfigureTorchThreads(int threads);
// e.g. "intra-op threads 1, inter-op threads 1, OpenBLAS threads 2, OpenBLAS kernels Haswell".
std::string DescribeTorchThreads();

}  // namespace fisherposer
