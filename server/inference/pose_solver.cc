#include "server/inference/pose_solver.h"

#include <torch/torch.h>

#include <stdexcept>

#include "model/matrix_fisher.h"
#include "model/tracker_features.h"

namespace fisherposer::server {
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
  const auto initial = InitialPoseHistory({}, torch::kFloat32);
  // Inputs are gathered into flat row-major buffers and handed to LibTorch in one piece:
  // per-element tensor writes cost microseconds each, thousands per session.
  std::vector<float> pos_buf, rot_buf, prev_buf;
  for (int64_t b = 0; b < B; ++b) {
    const auto& entries = windows[b]->entries();
    if (entries.empty()) throw std::invalid_argument("PoseSolver: empty session window");
    const int64_t n = static_cast<int64_t>(entries.size());
    const int64_t L = std::min<int64_t>(n, W), first = n - L;
    pos_buf.assign(n * 9, 0.0f);
    rot_buf.assign(n * 27, 0.0f);
    for (int64_t i = 0; i < n; ++i) {
      for (int d = 0; d < 3; ++d) {
        for (int k = 0; k < 3; ++k) pos_buf[(i * 3 + d) * 3 + k] = entries[i].frame.position[d][k];
        const Eigen::Matrix3f& R = entries[i].frame.rotation[d];
        for (int r = 0; r < 3; ++r)
          for (int c = 0; c < 3; ++c) rot_buf[((i * 3 + d) * 3 + r) * 3 + c] = R(r, c);
      }
    }
    const auto pos = torch::from_blob(pos_buf.data(), {n, 3, 3}).clone();
    const auto rot = torch::from_blob(rot_buf.data(), {n, 3, 3, 3}).clone();
    const auto window_pos = pos.narrow(0, first, L), window_rot = rot.narrow(0, first, L);
    const auto f = first > 0 ? ComputeTrackerFeatures(window_pos, window_rot, pos[first - 1])
                             : ComputeTrackerFeatures(window_pos, window_rot);
    x[b].narrow(0, 0, L).copy_(f.x);
    const auto yaw_all = HeadingYaw(rot.select(1, 0));  // [n]

    // p_t from the prediction of frame t-1, or, for a frame after skipped (unsolved) ones,
    // from the last solved frame before it; the rest pose where there is none.
    prev_buf.assign(L * kBodyJoints * 9, 0.0f);
    std::vector<int64_t> rows, source_rows;
    for (int64_t i = 0; i < L; ++i) {
      int64_t h = first + i - 1;
      while (h >= 0 && !entries[h].prediction) --h;
      if (h < 0) continue;
      rows.push_back(i);
      source_rows.push_back(h);
      const auto& prev = *entries[h].prediction;
      for (int j = 0; j < kBodyJoints; ++j) {
        const Eigen::Matrix3f& R = prev.model_rotations[j];
        for (int r = 0; r < 3; ++r)
          for (int c = 0; c < 3; ++c) prev_buf[(i * kBodyJoints + j) * 9 + r * 3 + c] = R(r, c);
      }
    }
    auto history = initial.unsqueeze(0).repeat({L, 1});
    if (!rows.empty()) {
      const auto index = torch::tensor(rows, torch::kLong);
      const auto prev_rot =
          torch::from_blob(prev_buf.data(), {L, kBodyJoints, 3, 3}).index_select(0, index);
      history.index_copy_(
          0, index,
          PoseHistoryFromPrevious(prev_rot,
                                  yaw_all.index_select(0, torch::tensor(source_rows, torch::kLong)),
                                  yaw_all.index_select(0, index + first)));
    }
    p[b].narrow(0, 0, L).copy_(history);
    lengths[b] = L;
    newest[b] = entries.back().frame.index;
  }
  const auto out = network_->Step(x.to(device_), p.to(device_), lengths.to(device_));
  const auto rot_out = out.rotation.cpu().contiguous();
  const auto conc =
      out.concentration.defined() ? out.concentration.cpu().contiguous() : torch::Tensor();
  const auto error_deg = conc.defined()
                             ? SummarizeConcentration(conc).expected_error_deg.contiguous()
                             : torch::Tensor();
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
