// The live sessions: open, find, resume, close, and reap the idle. Each session is released
// exactly once even when a client's close races the idle reaper (a bug seen in Triton's
// sequence batcher): removal happens under the registry lock and only the caller that
// removed it gets it back to release.
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <random>
#include <string>
#include <unordered_map>
#include <vector>

#include "server/session/clock.h"

namespace fisherposer::server {

struct SessionInfo {
  std::string id;
  std::array<uint8_t, 32> secret{};  // UDP HMAC key and resume credential
  std::string room;
  float user_height_m = 0;
  uint64_t opened_ns = 0;
};

template <typename State>
class SessionRegistry {
 public:
  struct Entry {
    SessionInfo info;
    State state;
    uint64_t last_activity_ns = 0;
    std::mutex mu;  // guards state
  };
  using Handle = std::shared_ptr<Entry>;

  SessionRegistry(const Clock& clock, uint64_t idle_timeout_ns, size_t max_sessions)
      : clock_(clock),
        idle_timeout_ns_(idle_timeout_ns),
        max_sessions_(max_sessions),
        rng_(std::random_device{}()) {}

  // nullptr when max_sessions are open.
  Handle Open(const std::string& room, float user_height_m) {
    std::lock_guard<std::mutex> lock(mu_);
    if (sessions_.size() >= max_sessions_) return nullptr;
    auto e = std::make_shared<Entry>();
    e->info.id = NewId();
    for (auto& b : e->info.secret) b = static_cast<uint8_t>(rng_());
    e->info.room = room;
    e->info.user_height_m = user_height_m;
    e->info.opened_ns = e->last_activity_ns = clock_.NowNs();
    sessions_[e->info.id] = e;
    return e;
  }

  // Marks activity; nullptr for unknown (or reaped) sessions.
  Handle Touch(const std::string& id) {
    std::lock_guard<std::mutex> lock(mu_);
    const auto it = sessions_.find(id);
    if (it == sessions_.end()) return nullptr;
    it->second->last_activity_ns = clock_.NowNs();
    return it->second;
  }

  // Looks a session up without marking activity (e.g. before a datagram is authenticated).
  Handle Find(const std::string& id) const {
    std::lock_guard<std::mutex> lock(mu_);
    const auto it = sessions_.find(id);
    return it == sessions_.end() ? nullptr : it->second;
  }

  // Resume after a dropped connection: needs the session's secret.
  Handle Resume(const std::string& id, const std::array<uint8_t, 32>& secret) {
    auto h = Touch(id);
    return h && h->info.secret == secret ? h : nullptr;
  }

  // Removes and returns the session (for its one release), or nullptr if already gone.
  Handle Close(const std::string& id) {
    std::lock_guard<std::mutex> lock(mu_);
    const auto it = sessions_.find(id);
    if (it == sessions_.end()) return nullptr;
    auto h = it->second;
    sessions_.erase(it);
    return h;
  }

  // Removes and returns every session idle for longer than the timeout.
  std::vector<Handle> ReapIdle() {
    std::lock_guard<std::mutex> lock(mu_);
    std::vector<Handle> reaped;
    const uint64_t now = clock_.NowNs();
    for (auto it = sessions_.begin(); it != sessions_.end();) {
      if (now - it->second->last_activity_ns > idle_timeout_ns_) {
        reaped.push_back(it->second);
        it = sessions_.erase(it);
      } else {
        ++it;
      }
    }
    return reaped;
  }

  std::vector<Handle> InRoom(const std::string& room) const {
    std::lock_guard<std::mutex> lock(mu_);
    std::vector<Handle> out;
    for (const auto& [id, h] : sessions_)
      if (h->info.room == room) out.push_back(h);
    return out;
  }

  size_t size() const {
    std::lock_guard<std::mutex> lock(mu_);
    return sessions_.size();
  }

 private:
  std::string NewId() {
    static const char* hex = "0123456789abcdef";
    std::string id;
    do {
      id.clear();
      for (int k = 0; k < 16; ++k) id += hex[rng_() % 16];
    } while (sessions_.count(id));
    return id;
  }

  const Clock& clock_;
  const uint64_t idle_timeout_ns_;
  const size_t max_sessions_;
  mutable std::mutex mu_;
  std::mt19937_64 rng_;
  std::unordered_map<std::string, Handle> sessions_;
};

}  // namespace fisherposer::server
