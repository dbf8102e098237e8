#include "model/streaming_window.h"

#include <stdexcept>

#include <torch/torch.h>

#include "model/tracker_features.h"

namespace fisherposer {

StreamingWindow::StreamingWindow(int window) : window_(window) {
  if (window < 1) throw std::invalid_argument("StreamingWindow: window must be >= 1");
}

void StreamingWindow::Push(const torch::Tensor& x_t, double yaw_t) {
  TORCH_CHECK(x_t.numel() == kTrackerFeatureDim, "x_t must have 45 values");
  const auto opts = torch::TensorOptions().dtype(torch::kFloat32);
  torch::Tensor p_t;
  if (has_frame_ && last_prediction_.defined()) {
    p_t = PoseHistoryFromPrevious(last_prediction_, torch::tensor(last_yaw_, torch::kFloat64).to(torch::kFloat32),
                                  torch::tensor(yaw_t, torch::kFloat64).to(torch::kFloat32));
  } else {
    p_t = InitialPoseHistory({}, opts);
  }
  x_.push_back(x_t.detach().reshape({kTrackerFeatureDim}).to(torch::kFloat32));
  p_.push_back(p_t.reshape({kPoseHistoryDim}));
  if (static_cast<int>(x_.size()) > window_) {
    x_.pop_front();
    p_.pop_front();
  }
  last_yaw_ = yaw_t;
  has_frame_ = true;
  last_prediction_ = torch::Tensor();  // must be set for the frame just pushed
}

void StreamingWindow::SetPrediction(const torch::Tensor& model_local_rotations) {
  last_prediction_ = model_local_rotations.detach().to(torch::kCPU, torch::kFloat32);
}

void StreamingWindow::CopyTo(torch::Tensor& x, torch::Tensor& p, int64_t b) const {
  const auto n = static_cast<int64_t>(x_.size());
  if (n == 0) return;
  x[b].narrow(0, 0, n).copy_(torch::stack(std::vector<torch::Tensor>(x_.begin(), x_.end())));
  p[b].narrow(0, 0, n).copy_(torch::stack(std::vector<torch::Tensor>(p_.begin(), p_.end())));
}

}  // namespace fisherposer
