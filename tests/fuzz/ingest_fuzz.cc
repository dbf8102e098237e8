// TrackerFrame -> FromProto -> validation -> LiveSession::Ingest, with arbitrary u64 times,
// sequences and floats: a sequence of length-prefixed serialized frames (or raw field values
// when a chunk does not parse), with solves completed in between. Nothing may hang, crash or
// do more work per sample than the catch-up bound (-timeout catches loops).
#include <cstddef>
#include <cstdint>
#include <cstring>

#include "fisherposer/v1/tracking.pb.h"
#include "server/edge/wire/proto_conversion.h"
#include "server/session/live_session.h"

using namespace fisherposer;
using namespace fisherposer::server;

namespace {
uint64_t U64(const uint8_t* p) {
  uint64_t v;
  std::memcpy(&v, p, 8);
  return v;
}
float F32(const uint8_t* p) {
  float v;
  std::memcpy(&v, p, 4);
  return v;
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 2) return 0;
  LiveSessionOptions o;
  o.window = 8;
  o.calibration_samples = 1 + data[0] % 4;
  o.rate_limit_hz = data[1] % 2 ? 0 : 300;
  LiveSession session(o, data[1] % 3 == 0 ? 1.7f : 0.0f);
  size_t pos = 2;
  uint64_t received = 1;
  while (pos < size) {
    const size_t n = data[pos++];
    const size_t take = std::min(n, size - pos);
    v1::TrackerFrame f;
    if (!f.ParseFromArray(data + pos, static_cast<int>(take)) && take >= 24) {
      f.Clear();  // raw values: sequence, time, a head position
      f.set_sequence(U64(data + pos));
      f.set_sample_time_ns(U64(data + pos + 8));
      f.mutable_head()->mutable_pose()->mutable_position()->set_y(F32(data + pos + 16));
      f.mutable_head()->mutable_pose()->mutable_orientation()->set_w(F32(data + pos + 20));
    }
    pos += take;
    received += 1'000'000 + (take << 20);
    const auto r = session.Ingest(FromProto(f), received);
    if (r.submit || session.in_flight()) {
      PosePrediction p;
      p.frame_index = session.solving().index;
      while (session.Complete(p)) p.frame_index = session.solving().index;
    }
    session.TakeSkipped();
  }
  return 0;
}
