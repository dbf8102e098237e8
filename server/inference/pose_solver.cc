#include "server/inference/pose_solver.h"

#include <torch/torch.h>

#include <algorithm>
#include <stdexcept>

#include "model/matrix_fisher.h"
#include "model/tracker_features.h"

namespace fisherposer::server {
namespace {

torch::Tensor RotationsTensor(const std::array<Eigen::Matrix3f, kBodyJoints>& rotations) {
  auto t = torch::empty({kBodyJoints, 3, 3});
  auto a = t.accessor<float, 3>();
  for (int j = 0; j < kBodyJoints; ++j)
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) a[j][r][c] = rotations[j](r, c);
  return t;
}

// The frames of entries [first, n) of a window as tensors [n-first,3,3] / [n-first,3,3,3].
void CopyFrames(const std::deque<ModelWindow::Entry>& entries, size_t first, float* pos, float* rot) {
  for (size_t i = first; i < entries.size(); ++i) {
    const auto& f = entries[i].frame;
    for (int d = 0; d < 3; ++d) {
      for (int k = 0; k < 3; ++k) *pos++ = f.position[d][k];
      for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) *rot++ = f.rotation[d](r, c);
    }
  }
}

// Tracker features and headings of entries [from, n) of a window; velocities from the entry
// before `from` when there is one (a window's entries are consecutive frames).
TrackerFeatures FeaturesOf(const std::deque<ModelWindow::Entry>& entries, size_t from) {
  const size_t first = from > 0 ? from - 1 : 0;
  const int64_t n = static_cast<int64_t>(entries.size() - first);
  std::vector<float> pos_buf(n * 9), rot_buf(n * 27);
  CopyFrames(entries, first, pos_buf.data(), rot_buf.data());
  const auto pos = torch::from_blob(pos_buf.data(), {n, 3, 3}).clone();
  const auto rot = torch::from_blob(rot_buf.data(), {n, 3, 3, 3}).clone();
  if (from == 0) return ComputeTrackerFeatures(pos, rot);
  return ComputeTrackerFeatures(pos.narrow(0, 1, n - 1), rot.narrow(0, 1, n - 1), pos[0]);
}

}  // namespace

PoseSolver::PoseSolver(FisherPoserNetwork network, torch::Device device, int64_t max_sessions)
    : network_(std::move(network)),
      device_(device),
      streamer_((network_->to(device_), network_->eval(), network_), max_sessions) {}

PoseSolver::SessionStream& PoseSolver::StreamFor(const std::string& session,
                                                 const std::vector<Request>& batch) {
  auto it = sessions_.find(session);
  if (it != sessions_.end()) return it->second;
  if (streamer_.open_streams() == streamer_.capacity()) {
    // Evict the least recently solved session that is not in this batch.
    auto victim = sessions_.end();
    for (auto s = sessions_.begin(); s != sessions_.end(); ++s) {
      const bool in_batch = std::any_of(batch.begin(), batch.end(), [&](const Request& r) { return r.session == s->first; });
      if (!in_batch && (victim == sessions_.end() || s->second.last_used < victim->second.last_used)) victim = s;
    }
    if (victim == sessions_.end()) throw std::length_error("PoseSolver: more sessions in one batch than streams");
    streamer_.Close(victim->second.stream);
    sessions_.erase(victim);
  }
  SessionStream s;
  s.stream = streamer_.Open();
  return sessions_.emplace(session, s).first->second;
}

void PoseSolver::Release(const std::string& session) {
  const auto it = sessions_.find(session);
  if (it == sessions_.end()) return;
  streamer_.Close(it->second.stream);
  sessions_.erase(it);
}

std::vector<PosePrediction> PoseSolver::Solve(const std::vector<Request>& requests) {
  torch::NoGradGuard no_grad;
  ++tick_;
  const size_t B = requests.size();
  // Per request: its stream, the window entries still to feed ([from, n)), their features.
  struct Plan {
    SessionStream* stream;
    const std::deque<ModelWindow::Entry>* entries;
    size_t from;
    TrackerFeatures features;
  };
  std::vector<Plan> plans;
  size_t rounds = 0;
  for (const auto& r : requests) {
    if (!r.window || r.window->entries().empty()) throw std::invalid_argument("PoseSolver: empty session window");
    const auto& entries = r.window->entries();
    auto& s = StreamFor(r.session, requests);
    const uint64_t newest = entries.back().frame.index;
    const bool fresh = streamer_.frames(s.stream) == 0;
    size_t from = 0;
    if (!fresh && s.restarts == r.window->restarts() && s.last_fed < newest &&
        entries.front().frame.index <= s.last_fed) {
      from = static_cast<size_t>(s.last_fed + 1 - entries.front().frame.index);
      // The history of the first frame to feed: what the session fed back for the frame
      // before it (unset for an unsolved frame: the last one set stays).
      const auto& before = entries[from - 1];
      if (before.prediction) streamer_.SetHistory(s.stream, RotationsTensor(before.prediction->model_rotations));
    } else if (!fresh) {
      streamer_.Reset(s.stream);  // a new window (tracking gap) or a stream out of step: rebuild
    }
    s.restarts = r.window->restarts();
    s.last_fed = newest;
    s.last_used = tick_;
    plans.push_back({&s, &entries, from, {}});
    rounds = std::max(rounds, entries.size() - from);
  }

  // Features: the usual case (one new frame after one already fed) for all such sessions in one
  // call; backlogs and fresh windows one by one.
  {
    std::vector<size_t> single;
    for (size_t b = 0; b < B; ++b) {
      if (plans[b].from > 0 && plans[b].entries->size() - plans[b].from == 1) single.push_back(b);
      else plans[b].features = FeaturesOf(*plans[b].entries, plans[b].from);
    }
    if (!single.empty()) {
      const auto m = static_cast<int64_t>(single.size());
      std::vector<float> pos_buf(m * 18), rot_buf(m * 54);
      for (int64_t k = 0; k < m; ++k) {
        const auto& plan = plans[single[k]];
        CopyFrames(*plan.entries, plan.from - 1, pos_buf.data() + 18 * k, rot_buf.data() + 54 * k);
      }
      const auto pos = torch::from_blob(pos_buf.data(), {m, 2, 3, 3});
      const auto rot = torch::from_blob(rot_buf.data(), {m, 2, 3, 3, 3});
      const auto f = ComputeTrackerFeatures(pos.narrow(1, 1, 1), rot.narrow(1, 1, 1), pos.select(1, 0));
      for (int64_t k = 0; k < m; ++k) {
        auto& plan = plans[single[k]];
        plan.features.x = f.x[k];      // [1,45]
        plan.features.yaw = f.yaw[k];  // [1]
      }
    }
  }

  // Round k feeds each session's k-th frame from the end of its backlog, so that every
  // session's newest frame (the one solved) is in the last round, batched together.
  PoseOutput solved;
  try {
  for (size_t k = 0; k < rounds; ++k) {
    std::vector<PoseStreamer::Frame> frames;
    std::vector<std::pair<size_t, size_t>> fed;  // (request, entry)
    for (size_t b = 0; b < B; ++b) {
      const auto& plan = plans[b];
      const size_t n = plan.entries->size(), pending = n - plan.from;
      if (k + pending < rounds) continue;
      const size_t i = plan.from + (k + pending - rounds);
      const int64_t row = static_cast<int64_t>(i - plan.from);
      frames.push_back({plan.stream->stream, plan.features.x[row], plan.features.yaw[row].item<double>(),
                        /*solve=*/i + 1 == n});
      fed.emplace_back(b, i);
    }
    auto out = streamer_.Step(frames);
    if (k + 1 == rounds) solved = std::move(out);
    // A rebuilt backlog carries the predictions the session already has: they are the history.
    for (const auto& [b, i] : fed) {
      const auto& e = (*plans[b].entries)[i];
      if (i + 1 < plans[b].entries->size() && e.prediction)
        streamer_.SetHistory(plans[b].stream->stream, RotationsTensor(e.prediction->model_rotations));
    }
  }
  } catch (...) {
    // A stream may have advanced part way: every session of the batch is rebuilt next time.
    for (auto& plan : plans) streamer_.Reset(plan.stream->stream);
    throw;
  }

  const auto rot_out = solved.rotation.cpu().contiguous();
  const auto conc =
      solved.concentration.defined() ? solved.concentration.cpu().contiguous() : torch::Tensor();
  const auto error_deg = conc.defined()
                             ? SummarizeConcentration(conc).expected_error_deg.contiguous()
                             : torch::Tensor();
  std::vector<PosePrediction> result(B);
  for (size_t b = 0; b < B; ++b) {
    auto& r = result[b];
    r.frame_index = plans[b].entries->back().frame.index;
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
