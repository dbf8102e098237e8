#include "model/checkpoint_file.h"

#include <zlib.h>

#include <cstdio>
#include <sstream>

namespace fisherposer {
namespace {

uint32_t Crc32(const std::string& a, const std::string& b, const std::string& c) {
  uLong crc = crc32(0L, Z_NULL, 0);
  for (const std::string* s : {&a, &b, &c}) {
    size_t done = 0;
    while (done < s->size()) {  // crc32 takes uInt lengths
      const size_t n = std::min<size_t>(s->size() - done, size_t{1} << 30);
      crc = crc32(crc, reinterpret_cast<const Bytef*>(s->data() + done), static_cast<uInt>(n));
      done += n;
    }
  }
  return static_cast<uint32_t>(crc);
}

std::string CrcHex(const CheckpointSections& s) {
  char hex[16];
  std::snprintf(hex, sizeof(hex), "%08x", Crc32(s.config, s.calibration, s.payload));
  return hex;
}

[[noreturn]] void Fail(const std::string& path, const std::string& what) {
  throw CheckpointError("checkpoint '" + path + "': " + what);
}

// Exactly n bytes from `in`, read in chunks so that a size the header invents is never
// allocated up front; false when the stream ends first.
bool ReadExactly(std::istream& in, size_t n, std::string& out) {
  out.clear();
  char chunk[1 << 16];
  while (out.size() < n) {
    const size_t want = std::min(sizeof(chunk), n - out.size());
    in.read(chunk, static_cast<std::streamsize>(want));
    const auto got = static_cast<size_t>(in.gcount());
    out.append(chunk, got);
    if (got < want) return false;
  }
  return true;
}

}  // namespace

std::string EncodeCheckpointFile(const CheckpointSections& s) {
  std::ostringstream out;
  out << "FISHERPOSER-CHECKPOINT " << kCheckpointFormatVersion << "\n"
      << "config-bytes " << s.config.size() << "\n"
      << "calibration-bytes " << s.calibration.size() << "\n"
      << "payload-bytes " << s.payload.size() << " crc32 " << CrcHex(s) << "\n"
      << s.config << s.calibration << s.payload;
  return out.str();
}

CheckpointSections DecodeCheckpointFile(std::istream& in, const std::string& path,
                                        bool accept_version_1) {
  CheckpointSections s;
  std::string magic, key1, key2, key3, key_cal, crc_hex;
  long long config_bytes = 0, calibration_bytes = 0, payload_bytes = 0;
  if (!(in >> magic) || magic != "FISHERPOSER-CHECKPOINT")
    Fail(path, "not a FisherPoser checkpoint");
  if (!(in >> s.version)) Fail(path, "unreadable format version");
  if (s.version > kCheckpointFormatVersion) {
    Fail(path, "format version " + std::to_string(s.version) + " is newer than this program's (" +
                   std::to_string(kCheckpointFormatVersion) + "); upgrade fisherposer");
  }
  if (s.version < 1) Fail(path, "invalid format version " + std::to_string(s.version));
  if (s.version == 1 && !accept_version_1)
    Fail(path,
         "format version 1: a model of the old tracker convention (head and wrist joint frames, "
         "before the device convention of version 2); retrain it with this fisherposer");
  if (!(in >> key1 >> config_bytes) || key1 != "config-bytes" ||
      (s.version >= 3 &&
       (!(in >> key_cal >> calibration_bytes) || key_cal != "calibration-bytes")) ||
      !(in >> key2 >> payload_bytes >> key3 >> crc_hex) || key2 != "payload-bytes" ||
      key3 != "crc32") {
    Fail(path, "damaged header");
  }
  if (in.get() != '\n') Fail(path, "damaged header");
  constexpr long long kMaxText = 1 << 20, kMaxPayload = 1LL << 31;
  if (config_bytes < 0 || calibration_bytes < 0 || payload_bytes < 0 || config_bytes > kMaxText ||
      calibration_bytes > kMaxText || payload_bytes > kMaxPayload)
    Fail(path, "implausible sizes in header");
  const long long expected = config_bytes + calibration_bytes + payload_bytes;
  if (!ReadExactly(in, static_cast<size_t>(config_bytes), s.config) ||
      !ReadExactly(in, static_cast<size_t>(calibration_bytes), s.calibration) ||
      !ReadExactly(in, static_cast<size_t>(payload_bytes), s.payload)) {
    Fail(path, "truncated (expected " + std::to_string(expected) + " bytes after the header)");
  }
  if (in.peek() != std::istream::traits_type::eof()) Fail(path, "trailing bytes after payload");
  const std::string actual = CrcHex(s);
  if (crc_hex != actual)
    Fail(path, "CRC mismatch (file corrupted): header " + crc_hex + ", data " + actual);
  return s;
}

}  // namespace fisherposer
