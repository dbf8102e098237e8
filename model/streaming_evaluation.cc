#include "model/streaming_evaluation.h"

#include <torch/torch.h>

#include <algorithm>

#include "model/kinematics.h"
#include "model/losses.h"
#include "model/streaming_window.h"
#include "model/tracker_features.h"

namespace fisherposer {

std::vector<StreamedSequence> StreamSequences(
    FisherPoserNetwork& net, const std::vector<TrackerSignals>& trackers, int64_t max_batch,
    const std::vector<torch::Tensor>* ground_truth_history,
    const std::function<void(int64_t, int64_t)>& progress) {
  torch::NoGradGuard no_grad;
  int64_t total_frames = 0, done_frames = 0;
  for (const auto& tr : trackers) total_frames += tr.positions.size(0);
  net->eval();
  const int W = net->config().window;
  std::vector<StreamedSequence> out(trackers.size());
  // Longest first, so each batch holds sequences of similar length (less time spent on
  // batches where most sessions have ended).
  std::vector<size_t> order(trackers.size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) {
    return trackers[a].positions.size(0) > trackers[b].positions.size(0);
  });
  for (size_t first = 0; first < trackers.size(); first += max_batch) {
    const size_t last = std::min(trackers.size(), first + static_cast<size_t>(max_batch));
    const int64_t B = static_cast<int64_t>(last - first);
    std::vector<TrackerFeatures> feats;
    std::vector<StreamingWindow> windows(B, StreamingWindow(W));
    std::vector<std::vector<torch::Tensor>> rot(B), conc(B);
    int64_t max_frames = 0;
    for (size_t i = first; i < last; ++i) {
      const auto& tr = trackers[order[i]];
      feats.push_back(ComputeTrackerFeatures(tr.positions, tr.rotations));
      max_frames = std::max(max_frames, tr.positions.size(0));
    }
    for (int64_t t = 0; t < max_frames; ++t) {
      std::vector<int64_t> active;
      for (int64_t b = 0; b < B; ++b)
        if (t < feats[b].x.size(0)) active.push_back(b);
      const int64_t n = static_cast<int64_t>(active.size());
      auto x = torch::zeros({n, W, kTrackerFeatureDim}), p = torch::zeros({n, W, kPoseHistoryDim});
      auto lengths = torch::empty({n}, torch::kLong);
      for (int64_t k = 0; k < n; ++k) {
        auto& w = windows[active[k]];
        w.Push(feats[active[k]].x[t], feats[active[k]].yaw[t].item<double>());
        w.CopyTo(x, p, k);
        lengths[k] = w.length();
      }
      const auto step = net->Step(x, p, lengths);
      done_frames += n;
      if (progress && t % 250 == 0) progress(done_frames, total_frames);
      for (int64_t k = 0; k < n; ++k) {
        const int64_t b = active[k];
        if (ground_truth_history) {
          windows[b].SetPrediction(
              WorldToModelRotations((*ground_truth_history)[order[first + b]][t], feats[b].yaw[t]));
        } else {
          windows[b].SetPrediction(step.rotation[k]);
        }
        rot[active[k]].push_back(step.rotation[k]);
        if (step.concentration.defined()) conc[active[k]].push_back(step.concentration[k]);
      }
    }
    for (int64_t b = 0; b < B; ++b) {
      auto& s = out[order[first + b]];
      s.model_rotations = torch::stack(rot[b]);
      if (!conc[b].empty()) s.concentration = torch::stack(conc[b]);
      s.world_rotations = ModelToWorldRotations(s.model_rotations, feats[b].yaw);
      s.positions = AlignedWorldPositions(s.model_rotations, feats[b].yaw,
                                          trackers[order[first + b]].positions.select(1, 0));
    }
  }
  if (progress) progress(done_frames, total_frames);
  return out;
}

}  // namespace fisherposer
