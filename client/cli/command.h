// A subcommand of the `fisherposer` program.
#pragma once

#include <string>
#include <vector>

namespace fisherposer::cli {

struct Command {
  const char* name;
  const char* summary;
  // argv[0] is the subcommand name; returns the process exit status.
  int (*run)(int argc, char** argv);
};

int RunBenchModel(int argc, char** argv);
int RunBlendWeights(int argc, char** argv);
int RunDemo(int argc, char** argv);
int RunRetarget(int argc, char** argv);
int RunTrain(int argc, char** argv);
int RunEval(int argc, char** argv);
int RunServe(int argc, char** argv);
int RunReplay(int argc, char** argv);
int RunSubscribe(int argc, char** argv);
int RunSessions(int argc, char** argv);
int RunBench(int argc, char** argv);
int RunHidAdapter(int argc, char** argv);
int RunOpenXrAdapter(int argc, char** argv);

// Where the shipped model, the viewer's files and the replay fixtures live: beside an installed
// executable (<prefix>/share/fisherposer/), else where the build recorded.
std::string DefaultModelPath();
std::string DefaultViewerRoot();
std::string DefaultReplayData();

}  // namespace fisherposer::cli
