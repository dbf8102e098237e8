// fisherposer hid-adapter: 6-DoF trackers that speak HID -> a daemon session. The report
// layout comes from a YAML file (adapters/hid/report_layout.h); unplugging and replugging the
// device is handled; a broken stream is reopened as a resumed session. Runs until SIGINT or
// SIGTERM.
#include <pthread.h>
#include <boost/program_options.hpp>

#include <atomic>
#include <csignal>
#include <cstdio>
#include <iostream>
#include <mutex>
#include <thread>

#include "adapters/hid/hid_tracker_source.h"
#include "client/cli/command.h"
#include "client/cli/connection_options.h"
#include "client/cli/options.h"
#include "client/lib/tracking_client.h"
#include "server/edge/proto_conversion.h"

namespace fisherposer::cli {
namespace po = boost::program_options;

int RunHidAdapter(int argc, char** argv) {
  client::ClientOptions conn;
  std::string layout_path, room;
  float height = 0;
  po::options_description opts("fisherposer hid-adapter --layout FILE [options]");
  opts.add_options()("help,h", "show this help")("layout", po::value(&layout_path)->required(),
                                                 "YAML report layout (see docs/adapters.md)")(
      "room", po::value(&room)->default_value(""), "room to join")(
      "height", po::value(&height)->default_value(0.0f), "user height in metres (0: estimated)");
  AddConnectionOptions(opts, &conn);
  if (!ParseOptions(argc, argv, opts)) return 0;
  const auto layout = adapters::ReportLayout::FromYamlFile(layout_path);

  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGTERM);
  sigaddset(&signals, SIGINT);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);

  client::TrackingClient client(conn);
  client::SessionTicket ticket;
  if (auto s = client.Open(room, height, &ticket); !s.ok())
    throw std::runtime_error("open: " + s.error_message());
  std::atomic<uint64_t> poses{0};
  std::mutex mu;
  auto stream = client.Stream([&](const v1::PoseFrame&) { ++poses; });
  adapters::HidTrackerSource source(
      adapters::MakeHidapiBackend(), layout, [&](const server::TrackerSample& s) {
        v1::TrackerFrame f;
        server::ToProto(s, ticket.id, &f);
        std::lock_guard<std::mutex> lock(mu);
        if (!stream->Send(f)) {  // the connection dropped: resume the session on a new stream
          stream->Finish();
          client::SessionTicket resumed;
          if (client.Resume(ticket, &resumed).ok())
            stream = client.Stream([&](const v1::PoseFrame&) { ++poses; });
        }
      });
  source.Start();
  std::printf("hid-adapter: session %s, waiting for %04x:%04x\n", ticket.id.c_str(),
              layout.vendor_id, layout.product_id);
  std::atomic<bool> done{false};
  std::thread status([&] {
    while (!done) {
      for (int k = 0; k < 20 && !done; ++k)
        std::this_thread::sleep_for(std::chrono::milliseconds(100));
      const auto st = source.stats();
      std::printf(
          "hid-adapter: %s, %lu reports (%lu undecodable), %lu poses\n",
          source.connected() ? "connected" : "no device", static_cast<unsigned long>(st.reports),
          static_cast<unsigned long>(st.undecodable), static_cast<unsigned long>(poses.load()));
      std::fflush(stdout);
    }
  });
  int sig = 0;
  sigwait(&signals, &sig);
  done = true;
  status.join();
  source.Stop();
  {
    std::lock_guard<std::mutex> lock(mu);
    stream->CloseSending();
    stream->Finish();
  }
  client.Close(ticket.id);
  return 0;
}

}  // namespace fisherposer::cli
