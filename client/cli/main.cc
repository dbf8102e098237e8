// fisherposer: the project's one command-line program. Subcommands are registered here.
#include <cstring>
#include <exception>
#include <iostream>

#include "client/cli/command.h"

namespace {

using fisherposer::cli::Command;

const Command kCommands[] = {
    {"serve", "the live-tracking daemon (gRPC + UDP in, poses out to subscribers)",
     fisherposer::cli::RunServe},
    {"replay", "the replay adapter: motion files -> fake HMD/controller sessions -> a daemon",
     fisherposer::cli::RunReplay},
    {"subscribe", "watch sessions or a room: pose lines or JSON lines",
     fisherposer::cli::RunSubscribe},
    {"sessions", "list the open sessions (of every daemon, in a cluster)",
     fisherposer::cli::RunSessions},
    {"hid-adapter", "6-DoF HID trackers (report layout from a config) -> a daemon session",
     fisherposer::cli::RunHidAdapter},
    {"openxr-adapter", "a headless OpenXR client beside the headset app -> a daemon session",
     fisherposer::cli::RunOpenXrAdapter},
    {"bench", "load generator: latency percentiles and the most sessions at 60 Hz",
     fisherposer::cli::RunBench},
    {"demo", "stream a synthetic walk through the model and print poses as they come out",
     fisherposer::cli::RunDemo},
    {"retarget", "motion files (BVH) -> SMPL-22 at 60 fps -> a training cache",
     fisherposer::cli::RunRetarget},
    {"train", "train a FisherPoser variant on motion caches (resumable)",
     fisherposer::cli::RunTrain},
    {"blend-weights", "a checkpoint part-way between two of one architecture (after a fine-tuning)",
     fisherposer::cli::RunBlendWeights},
    {"eval", "stream motion through a model as the daemon does; the peers' metrics",
     fisherposer::cli::RunEval},
    {"bench-model", "time the live streaming step for several batch sizes",
     fisherposer::cli::RunBenchModel},
};

void PrintUsage(std::ostream& os) {
  os << "usage: fisherposer <command> [options]\n\ncommands:\n";
  for (const auto& c : kCommands)
    os << "  " << c.name << std::string(16 - std::strlen(c.name), ' ') << c.summary << "\n";
  os << "\nRun 'fisherposer <command> --help' for a command's options.\n";
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2 || std::strcmp(argv[1], "--help") == 0 || std::strcmp(argv[1], "-h") == 0 ||
      std::strcmp(argv[1], "help") == 0) {
    PrintUsage(std::cout);
    return argc < 2 ? 2 : 0;
  }
  for (const auto& c : kCommands) {
    if (std::strcmp(argv[1], c.name) == 0) {
      try {
        return c.run(argc - 1, argv + 1);
      } catch (const std::exception& e) {
        std::cerr << "fisherposer " << c.name << ": error: " << e.what() << "\n";
        return 1;
      }
    }
  }
  std::cerr << "fisherposer: unknown command '" << argv[1] << "'\n\n";
  PrintUsage(std::cerr);
  return 2;
}
