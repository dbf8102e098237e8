#include "server/cluster/directory_heartbeat.h"

#include <spdlog/spdlog.h>

#include "fisherposer/v1/cluster.pb.h"
#include "server/cluster/subject_names.h"
#include "server/net/secure_random.h"

namespace fisherposer::server::cluster {

DirectoryHeartbeat::DirectoryHeartbeat(NatsConnection& nats, ClusterDirectory& directory,
                                       const ClusterOptions& o, std::string daemon_id,
                                       const Clock& clock, LocalSessions local, Ended on_ended)
    : nats_(nats),
      directory_(directory),
      options_(o),
      daemon_id_(std::move(daemon_id)),
      clock_(clock),
      local_(std::move(local)),
      on_ended_(std::move(on_ended)),
      run_([] {
        uint64_t r = 0;
        SecureRandomBytes(reinterpret_cast<uint8_t*>(&r), sizeof r);
        return r;
      }()) {}

DirectoryHeartbeat::~DirectoryHeartbeat() { Stop(false); }

void DirectoryHeartbeat::Start() {
  sub_ =
      nats_.Subscribe(AllDirectorySubjects(), [this](const NatsMessage& m) { OnAnnouncement(m); });
  thread_ = std::thread([this] { Loop(); });
}

void DirectoryHeartbeat::AnnounceSoon() {
  std::lock_guard<std::mutex> lock(mu_);
  soon_ = true;
  cv_.notify_all();
}

void DirectoryHeartbeat::Stop(bool leaving) {
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (stop_) return;
    stop_ = true;
    cv_.notify_all();
  }
  if (thread_.joinable()) thread_.join();
  sub_.reset();
  if (leaving) {
    Announce(true);
    nats_.Flush(1000);
  }
}

void DirectoryHeartbeat::Loop() {
  const auto period = std::chrono::duration<double>(options_.heartbeat_s);
  std::unique_lock<std::mutex> lock(mu_);
  while (!stop_) {
    soon_ = false;
    lock.unlock();
    Announce(false);
    const auto gone = directory_.Expire(clock_.NowNs());
    if (!gone.empty()) {
      spdlog::get("net")->info("cluster: {} remote sessions ended with their daemon's silence",
                               gone.size());
      on_ended_(gone);
    }
    lock.lock();
    cv_.wait_for(lock, period, [&] { return stop_ || soon_; });
  }
}

void DirectoryHeartbeat::Announce(bool leaving) {
  v1::cluster::DaemonAnnouncement a;
  a.set_daemon_id(daemon_id_);
  a.set_run(run_);
  a.set_sequence(++sequence_);
  a.set_leaving(leaving);
  if (!leaving)
    for (const auto& s : local_()) {
      auto* e = a.add_sessions();
      e->set_session_id(s.session_id);
      e->set_room(s.room);
      e->set_token_sha256(s.token_sha256.data(), s.token_sha256.size());
    }
  nats_.Publish(DirectorySubject(daemon_id_), a.SerializeAsString());  // lost when down: the
                                                                       // next one says the same
}

void DirectoryHeartbeat::OnAnnouncement(const NatsMessage& m) {
  v1::cluster::DaemonAnnouncement in;
  if (!in.ParseFromArray(m.data, m.size) || in.daemon_id().empty() ||
      m.subject != DirectorySubject(in.daemon_id()))
    return;
  Announcement a;
  a.daemon_id = in.daemon_id();
  a.run = in.run();
  a.sequence = in.sequence();
  a.leaving = in.leaving();
  for (const auto& e : in.sessions()) {
    RemoteSession s;
    s.session_id = e.session_id();
    s.room = e.room();
    s.daemon_id = a.daemon_id;
    if (e.token_sha256().size() == s.token_sha256.size())
      std::copy(e.token_sha256().begin(), e.token_sha256().end(), s.token_sha256.begin());
    a.sessions.push_back(std::move(s));
  }
  const auto gone = directory_.Apply(a, clock_.NowNs());
  if (a.leaving)
    spdlog::get("net")->info("cluster: daemon {} left ({} sessions ended)", a.daemon_id,
                             gone.size());
  if (!gone.empty()) on_ended_(gone);
}

}  // namespace fisherposer::server::cluster
