#include "server/edge/recording/ingress_recording.h"

#include <spdlog/spdlog.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <stdexcept>

namespace fisherposer::server {
namespace {
constexpr char kMagic[] = "FPREC1\n";
constexpr size_t kMagicBytes = sizeof(kMagic) - 1;

template <typename T>
void PutLe(std::ostream& out, T v) {
  for (size_t i = 0; i < sizeof(T); ++i) out.put(static_cast<char>((v >> (8 * i)) & 0xff));
}

template <typename T>
bool GetLe(std::istream& in, T* v) {
  *v = 0;
  for (size_t i = 0; i < sizeof(T); ++i) {
    const int c = in.get();
    if (c == EOF) return false;
    *v |= static_cast<T>(static_cast<uint8_t>(c)) << (8 * i);
  }
  return true;
}
}  // namespace

IngressRecorder::IngressRecorder(std::string dir, uint64_t max_bytes, MetricsRegistry* metrics)
    : dir_(std::move(dir)), max_bytes_(max_bytes) {
  std::filesystem::create_directories(dir_);
  if (metrics) {
    written_ = &metrics->GetCounter("fisherposer_recording_bytes_total",
                                    "Bytes written to session recordings");
    const char* help = "Tracker frames not recorded, by reason";
    over_budget_ = &metrics->GetCounter("fisherposer_recording_frames_dropped_total", help,
                                        "reason=\"budget\"");
    write_errors_ = &metrics->GetCounter("fisherposer_recording_frames_dropped_total", help,
                                         "reason=\"write_error\"");
  }
}

bool IngressRecorder::Record(const std::string& session_id, const v1::TrackerFrame& frame,
                             uint64_t received_ns) {
  // Session ids are 16 hex characters from the registry, so they are safe file names.
  const std::string bytes = frame.SerializeAsString();
  const uint64_t record_bytes = 12 + bytes.size();
  std::lock_guard<std::mutex> lock(mu_);
  const auto [it, created] = files_.try_emplace(session_id);
  auto& file = it->second;
  if (!created && !file) {  // this session's file failed earlier
    if (write_errors_) write_errors_->Inc();
    return false;
  }
  if (max_bytes_ > 0 && bytes_ + record_bytes + kMagicBytes > max_bytes_) {
    if (!budget_logged_ && spdlog::get("daemon"))
      spdlog::get("daemon")->warn("recording.max_bytes ({}) reached: recording stops", max_bytes_);
    budget_logged_ = true;
    if (over_budget_) over_budget_->Inc();
    if (created) files_.erase(it);
    return false;
  }
  if (created) {
    file = std::make_unique<std::ofstream>(dir_ + "/" + session_id + ".fprec",
                                           std::ios::binary | std::ios::app);
    if (*file && file->tellp() == 0) {
      file->write(kMagic, kMagicBytes);
      bytes_ += kMagicBytes;
    }
  }
  PutLe<uint64_t>(*file, received_ns);
  PutLe<uint32_t>(*file, static_cast<uint32_t>(bytes.size()));
  file->write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  if (!*file) {  // a failed write (ENOSPC) sets the stream's badbit when its buffer flushes
    if (spdlog::get("daemon"))
      spdlog::get("daemon")->error("recording {}: write failed ({}); that recording stops",
                                   session_id, std::strerror(errno));
    if (write_errors_) write_errors_->Inc();
    file.reset();
    return false;
  }
  bytes_ += record_bytes;
  if (written_) written_->Inc(record_bytes);
  return true;
}

void IngressRecorder::Close(const std::string& session_id) {
  std::lock_guard<std::mutex> lock(mu_);
  files_.erase(session_id);
}

std::vector<RecordedFrame> ReadIngressRecording(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error(path + ": cannot read the recording");
  std::string magic(kMagicBytes, '\0');
  in.read(magic.data(), static_cast<std::streamsize>(kMagicBytes));
  if (magic != kMagic)
    throw std::runtime_error(path + ": not a FisherPoser ingress recording (bad magic)");
  std::vector<RecordedFrame> out;
  for (;;) {
    RecordedFrame r;
    uint32_t length = 0;
    if (!GetLe(in, &r.received_ns) || !GetLe(in, &length)) break;
    if (length > (1u << 20))
      throw std::runtime_error(path + ": corrupt record (length " + std::to_string(length) + ")");
    std::string bytes(length, '\0');
    if (!in.read(bytes.data(), length)) break;  // truncated tail
    if (!r.frame.ParseFromString(bytes))
      throw std::runtime_error(path + ": corrupt record " + std::to_string(out.size()));
    out.push_back(std::move(r));
  }
  return out;
}

}  // namespace fisherposer::server
