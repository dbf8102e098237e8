// The last W model inputs of one tracked sequence, fed with the model's own predictions as
// pose history: the autoregressive loop of the supplement, shared by the demo, offline
// streaming evaluation and the daemon's sessions. A value type; the model stays stateless.
#pragma once

#include <deque>

#include <torch/types.h>

namespace fisherposer {

class StreamingWindow {
 public:
  explicit StreamingWindow(int window);

  // Appends frame t: its tracker features x_t [45] and canonical heading yaw_t. Its pose
  // history p_t comes from the prediction set for frame t-1 (the rest pose if none).
  void Push(const torch::Tensor& x_t, double yaw_t);
  // Records the model's prediction for the newest frame (model-frame local rotations
  // [22,3,3]); it becomes the next frame's history.
  void SetPrediction(const torch::Tensor& model_local_rotations);

  int length() const { return static_cast<int>(x_.size()); }
  int window() const { return window_; }
  // Copies this window, left-aligned, into row b of x [B,W,45] and p [B,W,198].
  void CopyTo(torch::Tensor& x, torch::Tensor& p, int64_t b) const;

 private:
  int window_;
  std::deque<torch::Tensor> x_, p_;
  torch::Tensor last_prediction_;
  double last_yaw_ = 0.0;
  bool has_frame_ = false;
};

}  // namespace fisherposer
