// Session recordings for QA: the raw ingress of a session (every tracker frame as it arrived,
// that passed the rate limit and validation, as it arrived, with the daemon's receive time) in
// one file per session, and the reader that replays them through the same ingest path.
// A disk budget caps what one daemon run writes; a failed write (ENOSPC, EIO) stops that
// session's file and is counted, never thrown into the ingest path.
//
// File: "FPREC1\n", then records of [u64 received_ns LE][u32 length LE][TrackerFrame bytes].
// A truncated last record (the daemon stopped mid-write) is ignored by the reader.
// Records reach the file once kFlushIntervalNs has passed since the last write (or 64 KiB
// wait), checked on each record and by WriteDue() (the daemon calls it every 250 ms), so a
// daemon killed outright (kill -9, OOM) loses at most the last 0.35 s of each recording; Close
// writes the rest and fsyncs, so a session that ended is on disk even if the machine then
// loses power.
#pragma once

#include <cstdint>
#include <fstream>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "fisherposer/v1/tracking.pb.h"
#include "server/metrics/metrics_registry.h"

namespace fisherposer::server {

class IngressRecorder {
 public:
  static constexpr uint64_t kFlushIntervalNs = 100'000'000;  // 100 ms
  ~IngressRecorder();
  // Creates `dir` when needed; files are <dir>/<session id>.fprec. max_bytes: the most this
  // recorder writes in all (0: no budget). metrics may be null.
  explicit IngressRecorder(std::string dir, uint64_t max_bytes = 0,
                           MetricsRegistry* metrics = nullptr);
  // False when the frame was not recorded (budget spent, or the file failed).
  bool Record(const std::string& session_id, const v1::TrackerFrame& frame, uint64_t received_ns);
  void Close(const std::string& session_id);  // writes, fsyncs and closes that session's file
  void WriteDue();  // writes every file's records that have waited kFlushIntervalNs
  const std::string& dir() const { return dir_; }

 private:
  std::string dir_;
  const uint64_t max_bytes_;
  Counter* written_ = nullptr;
  Counter* over_budget_ = nullptr;
  Counter* write_errors_ = nullptr;
  std::mutex mu_;
  uint64_t bytes_ = 0;
  bool budget_logged_ = false;
  struct File {
    int fd = -1;
    std::string pending;  // records not yet written
    uint64_t last_write_ns = 0;
  };
  // Writes what is pending; false (and the error logged and counted) when it failed.
  bool WritePending(const std::string& session_id, File& f);
  void CloseFile(const std::string& session_id, File& f);
  std::map<std::string, std::unique_ptr<File>> files_;  // null: failed, stays off
};

struct RecordedFrame {
  uint64_t received_ns = 0;
  v1::TrackerFrame frame;
};
// Throws std::runtime_error naming the file when it is missing or not a recording.
std::vector<RecordedFrame> ReadIngressRecording(const std::string& path);

}  // namespace fisherposer::server
