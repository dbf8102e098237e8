#include "server/edge/ingress_recording.h"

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

IngressRecorder::IngressRecorder(std::string dir) : dir_(std::move(dir)) {
  std::filesystem::create_directories(dir_);
}

void IngressRecorder::Record(const std::string& session_id, const v1::TrackerFrame& frame,
                             uint64_t received_ns) {
  // Session ids are 16 hex characters from the registry, so they are safe file names.
  const std::string bytes = frame.SerializeAsString();
  std::lock_guard<std::mutex> lock(mu_);
  auto& file = files_[session_id];
  if (!file) {
    file = std::make_unique<std::ofstream>(dir_ + "/" + session_id + ".fprec",
                                           std::ios::binary | std::ios::app);
    if (file->tellp() == 0) file->write(kMagic, kMagicBytes);
  }
  PutLe<uint64_t>(*file, received_ns);
  PutLe<uint32_t>(*file, static_cast<uint32_t>(bytes.size()));
  file->write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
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
