// The only place protobuf types meet the server core: wire TrackerFrame -> TrackerSample and
// PoseResult -> wire PoseFrame. Everything behind it is protobuf-free.
#pragma once

#include "fisherposer/v1/tracking.pb.h"
#include "server/publish/pose_result.h"
#include "server/session/tracker_sample.h"

namespace fisherposer::server {

// OpenXR poses as sent; a device counts as tracked when its flags say both position and
// orientation are VALID (the TRACKED bits are informational: an inferred pose is still usable).
TrackerSample FromProto(const v1::TrackerFrame& frame);
void ToProto(const TrackerSample& sample, const std::string& session_id, v1::TrackerFrame* out);
void ToProto(const PoseResult& pose, v1::PoseFrame* out);  // an end marker: id, flag, time
// A pose from another daemon (the cluster bus); false when it is not a whole body. Room and
// origin are not in the frame (they travel in the subject and a header).
bool FromProto(const v1::PoseFrame& frame, PoseResult* out);

}  // namespace fisherposer::server
