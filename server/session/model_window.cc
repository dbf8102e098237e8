#include "server/session/model_window.h"

namespace fisherposer::server {

void ModelWindow::Push(const ModelFrame& frame) {
  if (!entries_.empty() && frame.index != entries_.back().frame.index + 1) {
    entries_.clear();
    ++restarts_;
  }
  entries_.push_back({frame, std::nullopt});
  while (static_cast<int>(entries_.size()) > window_ + 1) entries_.pop_front();
}

void ModelWindow::SetPrediction(const PosePrediction& prediction) {
  if (!entries_.empty() && entries_.back().frame.index == prediction.frame_index)
    entries_.back().prediction = prediction;
}

}  // namespace fisherposer::server
