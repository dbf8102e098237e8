#include "server/inference/pose_solver.h"

#include <torch/torch.h>

#include <stdexcept>

#include "model/matrix_fisher.h"
#include "model/tracker_features.h"

namespace fisherposer::server {
namespace {

torch::Tensor ToTensor(const Eigen::Matrix3f& m) {
  auto t = torch::empty({3, 3});
  for (int a = 0; a < 3; ++a)
    for (int b = 0; b < 3; ++b) t[a][b] = m(a, b);
  return t;
}

}  // namespace

PoseSolver::PoseSolver(FisherPoserNetwork network, torch::Device device)
    : network_(std::move(network)), device_(device) {
  network_->to(device_);
  network_->eval();
}

std::vector<PosePrediction> PoseSolver::Solve(const std::vector<const ModelWindow*>& windows) {
  torch::NoGradGuard no_grad;
  const int W = network_->config().window;
  const int64_t B = static_cast<int64_t>(windows.size());
  auto x = torch::zeros({B, W, kTrackerFeatureDim}), p = torch::zeros({B, W, kPoseHistoryDim});
  auto lengths = torch::empty({B}, torch::kLong);
  std::vector<uint64_t> newest(B);
  for (int64_t b = 0; b < B; ++b) {
    const auto& entries = windows[b]->entries();
    if (entries.empty()) throw std::invalid_argument("PoseSolver: empty session window");
    const int64_t n = static_cast<int64_t>(entries.size());
    const int64_t L = std::min<int64_t>(n, W), first = n - L;
    // Raw trackers of the window's frames (and the one before, when there is one).
    auto pos = torch::empty({n, 3, 3}), rot = torch::empty({n, 3, 3, 3});
    for (int64_t i = 0; i < n; ++i) {
      for (int d = 0; d < 3; ++d) {
        for (int k = 0; k < 3; ++k) pos[i][d][k] = entries[i].frame.position[d][k];
        rot[i][d] = ToTensor(entries[i].frame.rotation[d]);
      }
    }
    const auto window_pos = pos.narrow(0, first, L), window_rot = rot.narrow(0, first, L);
    const auto f = first > 0 ? ComputeTrackerFeatures(window_pos, window_rot, pos[first - 1])
                             : ComputeTrackerFeatures(window_pos, window_rot);
    x[b].narrow(0, 0, L).copy_(f.x);
    const auto yaw_all = HeadingYaw(rot.select(1, 0));  // [n]
    for (int64_t i = 0; i < L; ++i) {
      const int64_t e = first + i;
      const auto& prev = e > 0 ? entries[e - 1].prediction : std::nullopt;
      if (prev) {
        std::vector<torch::Tensor> joints;
        for (const auto& m : prev->model_rotations) joints.push_back(ToTensor(m));
        p[b][i].copy_(PoseHistoryFromPrevious(torch::stack(joints), yaw_all[e - 1], yaw_all[e]));
      } else {
        p[b][i].copy_(InitialPoseHistory({}, torch::kFloat32));
      }
    }
    lengths[b] = L;
    newest[b] = entries.back().frame.index;
  }
  const auto out = network_->Step(x.to(device_), p.to(device_), lengths.to(device_));
  const auto rot_out = out.rotation.cpu().contiguous();
  const auto conc = out.concentration.defined() ? out.concentration.cpu().contiguous() : torch::Tensor();
  const auto error_deg = conc.defined() ? SummarizeConcentration(conc).expected_error_deg.contiguous() : torch::Tensor();
  std::vector<PosePrediction> result(B);
  for (int64_t b = 0; b < B; ++b) {
    auto& r = result[b];
    r.frame_index = newest[b];
    const torch::Tensor rb = rot_out[b];
    const auto ra = rb.accessor<float, 3>();
    for (int j = 0; j < kBodyJoints; ++j)
      for (int a = 0; a < 3; ++a)
        for (int c = 0; c < 3; ++c) r.model_rotations[j](a, c) = ra[j][a][c];
    if (conc.defined()) {
      r.has_concentration = true;
      const torch::Tensor cb = conc[b];
      const auto ca = cb.accessor<float, 2>();
      const torch::Tensor eb = error_deg[b];
      const auto ea = eb.accessor<float, 1>();
      for (int j = 0; j < kBodyJoints; ++j) {
        r.concentration[j] = Eigen::Vector3f(ca[j][0], ca[j][1], ca[j][2]);
        r.expected_error_deg[j] = ea[j];
      }
    }
  }
  return result;
}

}  // namespace fisherposer::server
