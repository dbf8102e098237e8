// Recalibration of the network's Matrix-Fisher confidence (issue 12). Per joint, a monotone
// map from the expected error the concentrations predict to the mean geodesic error actually
// seen on the validation split (isotonic regression over equal-count bins); applied by
// scaling a joint's concentrations so that their expected error becomes the mapped one. Fit
// by `fisherposer calibrate-confidence`, stored in the checkpoint (format 3), applied by the
// network's live Step, so `eval`, `replay` and the daemon publish the same confidence.
#pragma once

#include <array>
#include <string>
#include <utility>
#include <vector>

#include <torch/types.h>

#include "model/skeleton.h"

namespace fisherposer {

struct ConfidenceCalibration {
  // knots[j]: (predicted deg, calibrated deg), both non-decreasing; empty: identity.
  std::array<std::vector<std::pair<double, double>>, kNumJoints> knots;

  bool empty() const;
  // Piecewise linear between knots; proportional beyond them (0 stays 0), at most 120 deg.
  double Map(int joint, double predicted_deg) const;
  // concentration [...,22,3] -> recalibrated concentration, same shape.
  torch::Tensor Apply(const torch::Tensor& concentration) const;

  std::string ToText() const;
  // Throws std::invalid_argument for malformed text.
  static ConfidenceCalibration FromText(const std::string& text);
  // predicted_deg, actual_deg [N,22] over validation frames.
  static ConfidenceCalibration Fit(const torch::Tensor& predicted_deg,
                                   const torch::Tensor& actual_deg, int bins = 20);
};

}  // namespace fisherposer
