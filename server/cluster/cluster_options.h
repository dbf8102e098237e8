// Settings of the cluster link (cluster.* in the daemon config). Off while nats_url is empty.
#pragma once

#include <cstdint>
#include <string>

namespace fisherposer::server::cluster {

struct ClusterOptions {
  std::string nats_url;           // nats://host:4222 or tls://host:4222; comma-separated list
  std::string daemon_id;          // unique per daemon; empty: host name + random suffix
  std::string token;              // NATS auth token (or user:password in the URL)
  std::string credentials_file;   // NATS .creds file (JWT + NKey seed)
  std::string tls_ca;             // PEM CA bundle; set to use TLS
  std::string tls_cert, tls_key;  // client certificate for servers that verify clients
  double heartbeat_s = 1.0;       // directory announcement interval
  double directory_ttl_s = 3.0;   // a daemon silent this long is gone, with its sessions
  int64_t reconnect_buffer_bytes = 8 << 20;  // publishes held while disconnected; past it: dropped
  int64_t pending_messages_max = 8192;       // per subscription; a slow consumer drops beyond
  int64_t pending_bytes_max = 64 << 20;
  bool enabled() const { return !nats_url.empty(); }
};

}  // namespace fisherposer::server::cluster
