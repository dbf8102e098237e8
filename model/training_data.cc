#include "model/training_data.h"

#include <torch/torch.h>

#include <algorithm>
#include <stdexcept>

#include "model/kinematics.h"
#include "model/rotations.h"
#include "model/skeleton.h"
#include "model/tracker_features.h"
#include "model/tracker_synthesis.h"

namespace fisherposer {

bool IsValidationClip(const std::string& name, uint64_t seed, double fraction) {
  uint64_t h = 1469598103934665603ull ^ seed;  // FNV-1a, seeded
  for (unsigned char c : name) {
    h ^= c;
    h *= 1099511628211ull;
  }
  h ^= h >> 33;
  h *= 0xff51afd7ed558ccdull;
  h ^= h >> 33;
  return static_cast<double>(h % 1000000) / 1e6 < fraction;
}

TrainingSet::TrainingSet(std::vector<SmplMotion> clips, int64_t min_frames) : min_frames_(min_frames) {
  torch::NoGradGuard no_grad;
  for (auto& m : clips) {
    if (m.num_frames() < min_frames) continue;
    Clip c;
    c.motion = std::move(m);
    const auto pose = ForwardKinematics(c.motion.world_local_rotations, c.motion.root_positions, RestOffsets());
    c.positions = pose.positions.contiguous();
    const auto idx = torch::tensor({kHead, kLeftWrist, kRightWrist}, torch::kLong);
    c.tracker_positions = c.positions.index_select(1, idx).contiguous();
    c.tracker_rotations = pose.global_rotations.index_select(1, idx).contiguous();
    const auto f = ComputeTrackerFeatures(c.tracker_positions, c.tracker_rotations);
    c.x = f.x.contiguous();
    c.yaw = f.yaw.contiguous();
    const auto feet = c.positions.index_select(1, torch::tensor({7, 8, 10, 11}, torch::kLong));
    const double floor = feet.select(-1, 1).min().item<double>();
    c.contact = FootContactLabels(c.positions, floor, kModelFps);
    total_frames_ += c.motion.num_frames();
    cumulative_.push_back((cumulative_.empty() ? 0 : cumulative_.back()) + c.motion.num_frames() - min_frames + 1);
    clips_.push_back(std::move(c));
  }
}

TrainingBatch TrainingSet::Sample(int64_t batch, const SampleOptions& options, std::mt19937_64& rng) const {
  if (clips_.empty()) throw std::runtime_error("training set is empty");
  std::vector<std::pair<size_t, int64_t>> picks;
  std::uniform_int_distribution<int64_t> any(0, cumulative_.back() - 1);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (int64_t b = 0; b < batch; ++b) {
    const int64_t k = any(rng);
    const size_t ci = std::upper_bound(cumulative_.begin(), cumulative_.end(), k) - cumulative_.begin();
    const int64_t max_start = clips_[ci].motion.num_frames() - options.frames;
    int64_t start = u(rng) < options.session_start_probability ? 0 : std::uniform_int_distribution<int64_t>(0, max_start)(rng);
    picks.emplace_back(ci, start);
  }
  return Windows(picks, options, rng);
}

TrainingBatch TrainingSet::Windows(const std::vector<std::pair<size_t, int64_t>>& picks,
                                   const SampleOptions& options, std::mt19937_64& rng) const {
  torch::NoGradGuard no_grad;
  const int64_t T = options.frames;
  std::vector<torch::Tensor> xs, ps, rots, yaws, pos, contact;
  std::vector<int64_t> ci_list, start_list;
  std::normal_distribution<double> normal(0.0, 1.0);
  for (const auto& [ci, start] : picks) {
    const auto& c = clips_.at(ci);
    if (start < 0 || start + T > c.motion.num_frames()) throw std::out_of_range("window outside clip");
    auto world = c.motion.world_local_rotations.narrow(0, start, T);
    const auto yaw = c.yaw.narrow(0, start, T);
    torch::Tensor prev;
    if (start > 0) prev = c.motion.world_local_rotations[start - 1];
    // The history the network sees is perturbed; the targets are not.
    auto hist_world = world;
    if (options.history_noise_deg > 0) {
      const double s = options.history_noise_deg * M_PI / 180.0;
      auto noise = torch::empty({T, kNumJoints, 3}).normal_(0.0, s);
      hist_world = torch::matmul(world, AxisAngleToMatrix(noise));
      if (prev.defined()) prev = torch::matmul(prev, AxisAngleToMatrix(torch::empty({kNumJoints, 3}).normal_(0.0, s)));
    }
    ps.push_back(PoseHistoryFromWorldSequence(hist_world, yaw, prev));
    // Velocity of the first frame: from the previous frame, or zero when the window starts
    // the session, exactly as the live path does.
    if (options.realism) {
      const int64_t from = start > 0 ? start - 1 : 0, n = T + (start > 0 ? 1 : 0);
      TrackerRealism r = options.realism_options;
      r.seed = rng();
      const auto noisy = ApplyTrackerRealism(
          {c.tracker_positions.narrow(0, from, n), c.tracker_rotations.narrow(0, from, n)}, r);
      const auto pos_w = noisy.positions.narrow(0, n - T, T), rot_w = noisy.rotations.narrow(0, n - T, T);
      xs.push_back(start > 0 ? ComputeTrackerFeatures(pos_w, rot_w, noisy.positions[0]).x
                             : ComputeTrackerFeatures(pos_w, rot_w).x);
    } else if (start > 0) {
      xs.push_back(c.x.narrow(0, start, T));
    } else {
      xs.push_back(ComputeTrackerFeatures(c.tracker_positions.narrow(0, 0, T), c.tracker_rotations.narrow(0, 0, T)).x);
    }
    rots.push_back(WorldToModelRotations(world, yaw));
    yaws.push_back(yaw);
    pos.push_back(c.positions.narrow(0, start, T));
    contact.push_back(c.contact.narrow(0, start, T));
    ci_list.push_back(static_cast<int64_t>(ci));
    start_list.push_back(start);
  }
  TrainingBatch b;
  b.x = torch::stack(xs);
  b.p = torch::stack(ps);
  b.targets.model_rotations = torch::stack(rots);
  b.targets.yaw = torch::stack(yaws);
  b.targets.positions = torch::stack(pos);
  b.targets.contact = torch::stack(contact);
  b.clip_index = torch::tensor(ci_list);
  b.start = torch::tensor(start_list);
  return b;
}

}  // namespace fisherposer
