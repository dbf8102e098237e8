// Session recordings for QA: the raw ingress of a session (every tracker frame as it arrived,
// after authentication and before validation, with the daemon's receive time) in one file
// per session, and the reader that replays them through the same ingest path.
//
// File: "FPREC1\n", then records of [u64 received_ns LE][u32 length LE][TrackerFrame bytes].
// A truncated last record (the daemon stopped mid-write) is ignored by the reader.
#pragma once

#include <cstdint>
#include <fstream>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "fisherposer/v1/tracking.pb.h"

namespace fisherposer::server {

class IngressRecorder {
 public:
  // Creates `dir` when needed; files are <dir>/<session id>.fprec.
  explicit IngressRecorder(std::string dir);
  void Record(const std::string& session_id, const v1::TrackerFrame& frame, uint64_t received_ns);
  void Close(const std::string& session_id);  // flushes and closes that session's file
  const std::string& dir() const { return dir_; }

 private:
  std::string dir_;
  std::mutex mu_;
  std::map<std::string, std::unique_ptr<std::ofstream>> files_;
};

struct RecordedFrame {
  uint64_t received_ns = 0;
  v1::TrackerFrame frame;
};
// Throws std::runtime_error naming the file when it is missing or not a recording.
std::vector<RecordedFrame> ReadIngressRecording(const std::string& path);

}  // namespace fisherposer::server
