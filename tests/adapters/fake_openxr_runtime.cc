// A fake OpenXR runtime for the OpenXR adapter's tests: a shared library exporting the loader
// negotiation entry point, found by the real OpenXR loader through a runtime manifest named by
// XR_RUNTIME_JSON. It supports a headless session (XR_MND_headless), reference/view/action
// spaces and frame timing, and serves scripted poses: the HMD at 1.6 m swaying +-10 cm along
// X over 2 s, the grips at the sides; the left controller loses tracking for frames 30..39.
#include <openxr/openxr.h>

#include <cmath>
#include <cstring>
#include <map>
#include <mutex>
#include <string>

namespace {

// Loader <-> runtime negotiation (the OpenXR loader's loader_interfaces.h, not shipped by
// Debian's libopenxr-dev; layout per the OpenXR loader specification).
enum XrLoaderInterfaceStructs { kLoaderInfo = 1, kRuntimeRequest = 3 };
struct XrNegotiateLoaderInfo {
  int structType;
  uint32_t structVersion;
  size_t structSize;
  uint32_t minInterfaceVersion, maxInterfaceVersion;
  XrVersion minApiVersion, maxApiVersion;
};
struct XrNegotiateRuntimeRequest {
  int structType;
  uint32_t structVersion;
  size_t structSize;
  uint32_t runtimeInterfaceVersion;
  XrVersion runtimeApiVersion;
  PFN_xrGetInstanceProcAddr getInstanceProcAddr;
};

enum class SpaceKind { kStage, kView, kLeftGrip, kRightGrip };
std::mutex mu;
uint64_t next_handle = 1;
std::map<uint64_t, SpaceKind> spaces;
std::map<uint64_t, std::string> actions;  // action handle -> name
std::map<std::string, XrPath> paths;
uint64_t frame = 0;
bool ready_sent = false;
const XrTime kFramePeriod = 11'111'111;  // 90 Hz
const XrTime kStart = 1'000'000'000;

template <typename H>
H NewHandle() {
  return reinterpret_cast<H>(next_handle++);  // handles are opaque pointers on 64-bit
}
uint64_t Id(const void* h) { return reinterpret_cast<uint64_t>(h); }

XrResult EnumerateInstanceExtensionProperties(const char*, uint32_t capacity, uint32_t* count,
                                              XrExtensionProperties* props) {
  *count = 1;
  if (capacity == 0) return XR_SUCCESS;
  std::strcpy(props[0].extensionName, XR_MND_HEADLESS_EXTENSION_NAME);
  props[0].extensionVersion = 1;
  return XR_SUCCESS;
}
XrResult CreateInstance(const XrInstanceCreateInfo*, XrInstance* out) {
  std::lock_guard<std::mutex> lock(mu);
  *out = NewHandle<XrInstance>();
  return XR_SUCCESS;
}
XrResult DestroyInstance(XrInstance) { return XR_SUCCESS; }
XrResult GetInstanceProperties(XrInstance, XrInstanceProperties* p) {
  p->runtimeVersion = XR_MAKE_VERSION(0, 1, 0);
  std::strcpy(p->runtimeName, "FisherPoser fake runtime");
  return XR_SUCCESS;
}
XrResult GetSystem(XrInstance, const XrSystemGetInfo* info, XrSystemId* id) {
  if (info->formFactor != XR_FORM_FACTOR_HEAD_MOUNTED_DISPLAY)
    return XR_ERROR_FORM_FACTOR_UNSUPPORTED;
  *id = 42;
  return XR_SUCCESS;
}
XrResult CreateSession(XrInstance, const XrSessionCreateInfo* info, XrSession* out) {
  if (info->next != nullptr) return XR_ERROR_GRAPHICS_DEVICE_INVALID;  // headless only
  std::lock_guard<std::mutex> lock(mu);
  ready_sent = false;
  frame = 0;
  *out = NewHandle<XrSession>();
  return XR_SUCCESS;
}
XrResult DestroySession(XrSession) { return XR_SUCCESS; }
XrResult PollEvent(XrInstance, XrEventDataBuffer* event) {
  std::lock_guard<std::mutex> lock(mu);
  if (ready_sent) return XR_EVENT_UNAVAILABLE;
  ready_sent = true;
  auto* e = reinterpret_cast<XrEventDataSessionStateChanged*>(event);
  e->type = XR_TYPE_EVENT_DATA_SESSION_STATE_CHANGED;
  e->next = nullptr;
  e->state = XR_SESSION_STATE_READY;
  e->time = kStart;
  return XR_SUCCESS;
}
XrResult BeginSession(XrSession, const XrSessionBeginInfo*) { return XR_SUCCESS; }
XrResult EndSession(XrSession) { return XR_SUCCESS; }
XrResult CreateReferenceSpace(XrSession, const XrReferenceSpaceCreateInfo* info, XrSpace* out) {
  std::lock_guard<std::mutex> lock(mu);
  *out = NewHandle<XrSpace>();
  spaces[Id(*out)] = info->referenceSpaceType == XR_REFERENCE_SPACE_TYPE_VIEW ? SpaceKind::kView
                                                                              : SpaceKind::kStage;
  return XR_SUCCESS;
}
XrResult DestroySpace(XrSpace) { return XR_SUCCESS; }
XrResult StringToPath(XrInstance, const char* s, XrPath* out) {
  std::lock_guard<std::mutex> lock(mu);
  auto it = paths.find(s);
  if (it == paths.end()) it = paths.emplace(s, paths.size() + 1).first;
  *out = it->second;
  return XR_SUCCESS;
}
XrResult CreateActionSet(XrInstance, const XrActionSetCreateInfo*, XrActionSet* out) {
  std::lock_guard<std::mutex> lock(mu);
  *out = NewHandle<XrActionSet>();
  return XR_SUCCESS;
}
XrResult DestroyActionSet(XrActionSet) { return XR_SUCCESS; }
XrResult CreateAction(XrActionSet, const XrActionCreateInfo* info, XrAction* out) {
  std::lock_guard<std::mutex> lock(mu);
  *out = NewHandle<XrAction>();
  actions[Id(*out)] = info->actionName;
  return XR_SUCCESS;
}
XrResult DestroyAction(XrAction) { return XR_SUCCESS; }
XrResult SuggestBindings(XrInstance, const XrInteractionProfileSuggestedBinding*) {
  return XR_SUCCESS;
}
XrResult AttachActionSets(XrSession, const XrSessionActionSetsAttachInfo*) { return XR_SUCCESS; }
XrResult CreateActionSpace(XrSession, const XrActionSpaceCreateInfo* info, XrSpace* out) {
  std::lock_guard<std::mutex> lock(mu);
  // The subaction path says which hand.
  std::string hand;
  for (const auto& [s, p] : paths)
    if (p == info->subactionPath) hand = s;
  *out = NewHandle<XrSpace>();
  spaces[Id(*out)] = hand == "/user/hand/left" ? SpaceKind::kLeftGrip : SpaceKind::kRightGrip;
  return XR_SUCCESS;
}
XrResult SyncActions(XrSession, const XrActionsSyncInfo*) { return XR_SUCCESS; }
XrResult WaitFrame(XrSession, const XrFrameWaitInfo*, XrFrameState* state) {
  std::lock_guard<std::mutex> lock(mu);
  state->predictedDisplayTime = kStart + static_cast<XrTime>(frame) * kFramePeriod;
  state->predictedDisplayPeriod = kFramePeriod;
  state->shouldRender = XR_FALSE;
  ++frame;
  return XR_SUCCESS;
}
XrResult BeginFrame(XrSession, const XrFrameBeginInfo*) { return XR_SUCCESS; }
XrResult EndFrame(XrSession, const XrFrameEndInfo*) { return XR_SUCCESS; }
XrResult LocateSpace(XrSpace space, XrSpace, XrTime time, XrSpaceLocation* loc) {
  std::lock_guard<std::mutex> lock(mu);
  const auto it = spaces.find(Id(space));
  if (it == spaces.end()) return XR_ERROR_HANDLE_INVALID;
  const double t = (time - kStart) * 1e-9;
  const float sway = static_cast<float>(0.1 * std::sin(2 * M_PI * t / 2.0));
  const uint64_t k = static_cast<uint64_t>((time - kStart) / kFramePeriod);
  loc->locationFlags =
      XR_SPACE_LOCATION_ORIENTATION_VALID_BIT | XR_SPACE_LOCATION_POSITION_VALID_BIT |
      XR_SPACE_LOCATION_ORIENTATION_TRACKED_BIT | XR_SPACE_LOCATION_POSITION_TRACKED_BIT;
  loc->pose.orientation = {0, 0, 0, 1};
  switch (it->second) {
    case SpaceKind::kStage:
      loc->pose.position = {0, 0, 0};
      break;
    case SpaceKind::kView:
      loc->pose.position = {sway, 1.6f, 0};
      break;
    case SpaceKind::kLeftGrip:
      loc->pose.position = {sway - 0.2f, 0.9f, -0.1f};
      if (k >= 30 && k < 40) loc->locationFlags = 0;
      break;
    case SpaceKind::kRightGrip:
      loc->pose.position = {sway + 0.2f, 0.9f, -0.1f};
      break;
  }
  return XR_SUCCESS;
}
XrResult ResultToString(XrInstance, XrResult r, char buffer[XR_MAX_RESULT_STRING_SIZE]) {
  std::snprintf(buffer, XR_MAX_RESULT_STRING_SIZE, "XrResult(%d)", static_cast<int>(r));
  return XR_SUCCESS;
}

XrResult GetInstanceProcAddr(XrInstance, const char* name, PFN_xrVoidFunction* fn) {
  static const std::map<std::string, PFN_xrVoidFunction> table = {
#define FP_FN(N, F) {N, reinterpret_cast<PFN_xrVoidFunction>(&F)}
      FP_FN("xrGetInstanceProcAddr", GetInstanceProcAddr),
      FP_FN("xrEnumerateInstanceExtensionProperties", EnumerateInstanceExtensionProperties),
      FP_FN("xrCreateInstance", CreateInstance),
      FP_FN("xrDestroyInstance", DestroyInstance),
      FP_FN("xrGetInstanceProperties", GetInstanceProperties),
      FP_FN("xrGetSystem", GetSystem),
      FP_FN("xrCreateSession", CreateSession),
      FP_FN("xrDestroySession", DestroySession),
      FP_FN("xrPollEvent", PollEvent),
      FP_FN("xrBeginSession", BeginSession),
      FP_FN("xrEndSession", EndSession),
      FP_FN("xrCreateReferenceSpace", CreateReferenceSpace),
      FP_FN("xrDestroySpace", DestroySpace),
      FP_FN("xrStringToPath", StringToPath),
      FP_FN("xrCreateActionSet", CreateActionSet),
      FP_FN("xrDestroyActionSet", DestroyActionSet),
      FP_FN("xrCreateAction", CreateAction),
      FP_FN("xrDestroyAction", DestroyAction),
      FP_FN("xrSuggestInteractionProfileBindings", SuggestBindings),
      FP_FN("xrAttachSessionActionSets", AttachActionSets),
      FP_FN("xrCreateActionSpace", CreateActionSpace),
      FP_FN("xrSyncActions", SyncActions),
      FP_FN("xrWaitFrame", WaitFrame),
      FP_FN("xrBeginFrame", BeginFrame),
      FP_FN("xrEndFrame", EndFrame),
      FP_FN("xrLocateSpace", LocateSpace),
      FP_FN("xrResultToString", ResultToString),
#undef FP_FN
  };
  const auto it = table.find(name);
  if (it == table.end()) {
    *fn = nullptr;
    return XR_ERROR_FUNCTION_UNSUPPORTED;
  }
  *fn = it->second;
  return XR_SUCCESS;
}

}  // namespace

extern "C" __attribute__((visibility("default"))) XrResult xrNegotiateLoaderRuntimeInterface(
    const XrNegotiateLoaderInfo* info, XrNegotiateRuntimeRequest* request) {
  if (!info || info->structType != kLoaderInfo || !request ||
      request->structType != kRuntimeRequest)
    return XR_ERROR_INITIALIZATION_FAILED;
  request->runtimeInterfaceVersion = 1;
  request->runtimeApiVersion = XR_CURRENT_API_VERSION;
  request->getInstanceProcAddr = &GetInstanceProcAddr;
  return XR_SUCCESS;
}
