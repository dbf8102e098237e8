// A real nats-server (Debian's package) on 127.0.0.1 for cluster tests: a free port picked by
// the server itself (-p -1) the first time, the same port again after a restart.
#pragma once

#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "tests/support/child_process.h"

namespace fisherposer::testing {

class NatsServer {
 public:
  // extra: more nats-server flags (e.g. --auth TOKEN, --tls ...).
  explicit NatsServer(std::string name, std::vector<std::string> extra = {})
      : name_(std::move(name)), extra_(std::move(extra)) {
    Start();
  }

  void Start() {
    const auto log =
        (std::filesystem::temp_directory_path() / ("fp-" + name_ + "-" + std::to_string(getpid()) +
                                                   "-" + std::to_string(++starts_) + ".log"))
            .string();
    std::vector<std::string> argv{"nats-server", "-a", "127.0.0.1", "-p",
                                  port_ ? std::to_string(port_) : "-1"};
    argv.insert(argv.end(), extra_.begin(), extra_.end());
    process_ = std::make_unique<ChildProcess>(argv, log);
    const auto port = process_->WaitForLog(R"(Listening for client connections on [0-9.]+:(\d+))");
    if (!port) throw std::runtime_error("nats-server did not start: " + process_->Log());
    port_ = std::stoi(*port);
  }
  void Kill() { process_.reset(); }  // SIGKILL: no goodbye to the clients
  std::string url() const { return "nats://127.0.0.1:" + std::to_string(port_); }
  int port() const { return port_; }

 private:
  std::string name_;
  std::vector<std::string> extra_;
  int port_ = 0;
  int starts_ = 0;
  std::unique_ptr<ChildProcess> process_;
};

}  // namespace fisherposer::testing
