// The daemon's session table: the registry's entries hold each session's LiveSession, guarded
// by the entry's mutex.
#pragma once

#include <memory>

#include "server/session/live_session.h"
#include "server/session/session_registry.h"

namespace fisherposer::server {

using LiveSessionRegistry = SessionRegistry<std::unique_ptr<LiveSession>>;
using LiveSessionHandle = LiveSessionRegistry::Handle;

}  // namespace fisherposer::server
