#include "server/edge/recording/ingress_recording.h"

#include <spdlog/spdlog.h>

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstring>
#include <filesystem>
#include <stdexcept>

namespace fisherposer::server {
namespace {
constexpr char kMagic[] = "FPREC1\n";
constexpr size_t kMagicBytes = sizeof(kMagic) - 1;

template <typename T>
void PutLe(std::string& out, T v) {
  for (size_t i = 0; i < sizeof(T); ++i) out.push_back(static_cast<char>((v >> (8 * i)) & 0xff));
}

uint64_t MonotonicNs() {
  return static_cast<uint64_t>(std::chrono::duration_cast<std::chrono::nanoseconds>(
                                   std::chrono::steady_clock::now().time_since_epoch())
                                   .count());
}
constexpr size_t kMaxPendingBytes = 64 * 1024;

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
  const uint64_t now = MonotonicNs();
  if (created) {
    file = std::make_unique<File>();
    const std::string path = dir_ + "/" + session_id + ".fprec";
    file->fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_APPEND | O_CLOEXEC, 0644);
    if (file->fd < 0) {
      if (spdlog::get("daemon"))
        spdlog::get("daemon")->error("recording {}: cannot open ({}); not recorded", path,
                                     std::strerror(errno));
      if (write_errors_) write_errors_->Inc();
      file.reset();
      return false;
    }
    if (::lseek(file->fd, 0, SEEK_END) == 0) {
      file->pending.append(kMagic, kMagicBytes);
      bytes_ += kMagicBytes;
    }
    file->last_write_ns = now;
  }
  PutLe<uint64_t>(file->pending, received_ns);
  PutLe<uint32_t>(file->pending, static_cast<uint32_t>(bytes.size()));
  file->pending += bytes;
  bytes_ += record_bytes;
  if (written_) written_->Inc(record_bytes);
  if (file->pending.size() >= kMaxPendingBytes || now - file->last_write_ns >= kFlushIntervalNs) {
    file->last_write_ns = now;
    if (!WritePending(session_id, *file)) {
      CloseFile(session_id, *file);
      file.reset();
      return false;
    }
  }
  return true;
}

bool IngressRecorder::WritePending(const std::string& session_id, File& f) {
  size_t done = 0;
  while (done < f.pending.size()) {
    const ssize_t n = ::write(f.fd, f.pending.data() + done, f.pending.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {  // ENOSPC, EIO...
      if (spdlog::get("daemon"))
        spdlog::get("daemon")->error("recording {}: write failed ({}); that recording stops",
                                     session_id, std::strerror(errno));
      if (write_errors_) write_errors_->Inc();
      f.pending.clear();
      return false;
    }
    done += static_cast<size_t>(n);
  }
  f.pending.clear();
  return true;
}

void IngressRecorder::CloseFile(const std::string& session_id, File& f) {
  if (f.fd < 0) return;
  if (WritePending(session_id, f) && ::fsync(f.fd) != 0 && spdlog::get("daemon"))
    spdlog::get("daemon")->warn("recording {}: fsync failed ({})", session_id,
                                std::strerror(errno));
  ::close(f.fd);
  f.fd = -1;
}

void IngressRecorder::Close(const std::string& session_id) {
  std::lock_guard<std::mutex> lock(mu_);
  const auto it = files_.find(session_id);
  if (it == files_.end()) return;
  if (it->second) CloseFile(session_id, *it->second);
  files_.erase(it);
}

void IngressRecorder::WriteDue() {
  std::lock_guard<std::mutex> lock(mu_);
  const uint64_t now = MonotonicNs();
  for (auto& [id, f] : files_) {
    if (!f || f->pending.empty() || now - f->last_write_ns < kFlushIntervalNs) continue;
    f->last_write_ns = now;
    if (!WritePending(id, *f)) {
      CloseFile(id, *f);
      f.reset();
    }
  }
}

IngressRecorder::~IngressRecorder() {
  std::lock_guard<std::mutex> lock(mu_);
  for (auto& [id, f] : files_)
    if (f) CloseFile(id, *f);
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
