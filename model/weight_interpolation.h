// Weight-space interpolation of two networks of one architecture: every parameter and
// floating-point buffer becomes (1 - t) * a + t * b. With `a` the weights a fine-tuning
// started from and `b` its result, a point part-way keeps more of what the start could do
// while taking part of the fine-tuning's gain (WiSE-FT: Wortsman et al., "Robust fine-tuning
// of zero-shot models", CVPR 2022). Interpolating works because a fine-tuning from `a` stays
// in one basin of the loss; two independent trainings cannot be blended this way.
#pragma once

#include "model/fisherposer_network.h"

namespace fisherposer {

// A new network with `a`'s config and the blended weights, in eval mode and without a
// confidence recalibration (a recalibration belongs to one set of weights: fit it again).
// Throws std::invalid_argument when the architectures differ or t is outside [0, 1].
FisherPoserNetwork InterpolateWeights(const FisherPoserNetwork& a, const FisherPoserNetwork& b,
                                      double t);

}  // namespace fisherposer
