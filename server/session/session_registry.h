// The live sessions: open, find, resume, close, and reap the idle. Each session is released
// exactly once even when a client's close races the idle reaper (a bug seen in Triton's
// sequence batcher): removal happens under the registry lock and only the caller that
// removed it gets it back to release.
//
// Every id, UDP/resume secret and session token comes from RAND_bytes (SecureRandomBytes);
// credentials are compared in constant time. Sessions per owner (the client's address) are
// capped so that one client cannot take the whole table.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <unordered_map>
#include <utility>
#include <vector>

#include "server/net/secure_random.h"
#include "server/session/clock.h"

namespace fisherposer::server {

using SessionCredential = std::array<uint8_t, 32>;

struct SessionInfo {
  std::string id;
  SessionCredential secret{};  // UDP HMAC key and resume credential
  SessionCredential token{};   // fp-session-token: owns Stream, CloseSession, Subscribe by id
  std::string room;
  std::string owner;  // the client's address, for the per-address cap
  float user_height_m = 0;
  uint64_t opened_ns = 0;

  bool SecretMatches(const SessionCredential& s) const {
    return ConstantTimeEquals(secret.data(), secret.size(), s.data(), s.size());
  }
  bool TokenMatches(const uint8_t* t, size_t n) const {
    return ConstantTimeEquals(token.data(), token.size(), t, n);
  }
};

template <typename State>
class SessionRegistry {
 public:
  // One session: its fixed info, and its state behind the entry's own lock.
  class Entry {
   public:
    SessionInfo info;
    // Runs f(state) under the session's lock; returns what f returns.
    template <typename F>
    decltype(auto) WithState(F&& f) {
      std::lock_guard<std::mutex> lock(mu_);
      return std::forward<F>(f)(state_);
    }

   private:
    friend class SessionRegistry;
    State state_;
    uint64_t last_activity_ns_ = 0;  // guarded by the registry's lock
    std::mutex mu_;                  // guards state_
  };
  using Handle = std::shared_ptr<Entry>;

  enum class OpenRefusal { kNone, kTableFull, kOwnerFull };

  SessionRegistry(const Clock& clock, uint64_t idle_timeout_ns, size_t max_sessions,
                  size_t max_per_owner = 0)
      : clock_(clock),
        idle_timeout_ns_(idle_timeout_ns),
        max_sessions_(max_sessions),
        max_per_owner_(max_per_owner) {}

  // nullptr when max_sessions are open, or max_per_owner for this owner (refusal says which).
  Handle Open(const std::string& room, float user_height_m, const std::string& owner = "",
              OpenRefusal* refusal = nullptr) {
    std::lock_guard<std::mutex> lock(mu_);
    auto refuse = [&](OpenRefusal r) {
      if (refusal) *refusal = r;
      return nullptr;
    };
    if (sessions_.size() >= max_sessions_) return refuse(OpenRefusal::kTableFull);
    if (max_per_owner_ > 0 && !owner.empty() && per_owner_[owner] >= max_per_owner_)
      return refuse(OpenRefusal::kOwnerFull);
    auto e = std::make_shared<Entry>();
    e->info.id = NewId();
    SecureRandomBytes(e->info.secret.data(), e->info.secret.size());
    SecureRandomBytes(e->info.token.data(), e->info.token.size());
    e->info.room = room;
    e->info.owner = owner;
    e->info.user_height_m = user_height_m;
    e->info.opened_ns = e->last_activity_ns_ = clock_.NowNs();
    sessions_[e->info.id] = e;
    if (!owner.empty()) ++per_owner_[owner];
    if (refusal) *refusal = OpenRefusal::kNone;
    return e;
  }

  // Marks activity; nullptr for unknown (or reaped) sessions.
  Handle Touch(const std::string& id) {
    std::lock_guard<std::mutex> lock(mu_);
    const auto it = sessions_.find(id);
    if (it == sessions_.end()) return nullptr;
    it->second->last_activity_ns_ = clock_.NowNs();
    return it->second;
  }
  // Marks activity of a session already found; false when it was closed or reaped since.
  bool Touch(const Handle& h) {
    std::lock_guard<std::mutex> lock(mu_);
    const auto it = sessions_.find(h->info.id);
    if (it == sessions_.end() || it->second != h) return false;
    h->last_activity_ns_ = clock_.NowNs();
    return true;
  }

  // Looks a session up without marking activity (e.g. before a datagram is authenticated).
  Handle Find(const std::string& id) const {
    std::lock_guard<std::mutex> lock(mu_);
    const auto it = sessions_.find(id);
    return it == sessions_.end() ? nullptr : it->second;
  }

  // Resume after a dropped connection: needs the session's secret (compared in constant
  // time; a wrong secret marks no activity).
  Handle Resume(const std::string& id, const SessionCredential& secret) {
    auto h = Find(id);
    if (!h || !h->info.SecretMatches(secret)) return nullptr;
    return Touch(h) ? h : nullptr;
  }

  // Removes and returns the session (for its one release), or nullptr if already gone.
  Handle Close(const std::string& id) {
    std::lock_guard<std::mutex> lock(mu_);
    const auto it = sessions_.find(id);
    if (it == sessions_.end()) return nullptr;
    auto h = it->second;
    EraseLocked(it);
    return h;
  }

  // Removes and returns every session idle for longer than the timeout.
  std::vector<Handle> ReapIdle() {
    std::lock_guard<std::mutex> lock(mu_);
    std::vector<Handle> reaped;
    const uint64_t now = clock_.NowNs();
    for (auto it = sessions_.begin(); it != sessions_.end();) {
      if (now - it->second->last_activity_ns_ > idle_timeout_ns_) {
        reaped.push_back(it->second);
        it = EraseLocked(it);
      } else {
        ++it;
      }
    }
    return reaped;
  }

  std::vector<Handle> All() const {
    std::lock_guard<std::mutex> lock(mu_);
    std::vector<Handle> out;
    for (const auto& [id, h] : sessions_) out.push_back(h);
    return out;
  }

  size_t size() const {
    std::lock_guard<std::mutex> lock(mu_);
    return sessions_.size();
  }

 private:
  using Map = std::unordered_map<std::string, Handle>;
  typename Map::iterator EraseLocked(typename Map::iterator it) {
    const std::string& owner = it->second->info.owner;
    if (!owner.empty()) {
      const auto o = per_owner_.find(owner);
      if (o != per_owner_.end() && --o->second == 0) per_owner_.erase(o);
    }
    return sessions_.erase(it);
  }

  // 16 hex digits (64 random bits): public (subscribers and viewers see ids), so it grants
  // nothing by itself; the token and the secret do.
  std::string NewId() const {
    std::string id;
    do {
      const auto bytes = SecureRandomArray<8>();
      id = ToHex(bytes.data(), bytes.size());
    } while (sessions_.count(id));
    return id;
  }

  const Clock& clock_;
  const uint64_t idle_timeout_ns_;
  const size_t max_sessions_;
  const size_t max_per_owner_;
  mutable std::mutex mu_;
  Map sessions_;
  std::unordered_map<std::string, size_t> per_owner_;
};

}  // namespace fisherposer::server
