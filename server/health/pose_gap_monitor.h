// Whether sessions get poses: for each session, when its last accepted sample arrived and
// when its last pose went out. A session that is still sending (a sample within the gap
// limit) but has had no pose for longer than the limit is starved; the daemon's health turns
// NOT_SERVING while any is, so that an orchestrator sees what users see (the workers can be
// alive and idle while a session's frames never get solved).
#pragma once

#include <cstdint>
#include <mutex>
#include <string>
#include <unordered_map>

namespace fisherposer::server {

class PoseGapMonitor {
 public:
  void SampleAccepted(const std::string& session_id, uint64_t now_ns);
  void PosePublished(const std::string& session_id, uint64_t now_ns);
  void Forget(const std::string& session_id);
  // The longest time any still-sending session has gone without a pose, in ns (0: none).
  uint64_t LongestGapNs(uint64_t now_ns, uint64_t still_sending_ns) const;

 private:
  struct Times {
    uint64_t first_unserved_ns = 0;  // the oldest sample after the last pose (0: none)
    uint64_t last_sample_ns = 0;
  };
  mutable std::mutex mu_;
  std::unordered_map<std::string, Times> sessions_;
};

}  // namespace fisherposer::server
