// Shared command-line plumbing of the subcommands.
#pragma once

#include <boost/program_options.hpp>

#include <string>

#include "model/fisherposer_network.h"

namespace fisherposer::cli {

// Parses argv into the variables bound in `opts`. Returns false when --help was asked for
// (the help has been printed); throws on bad options.
bool ParseOptions(int argc, char** argv, const boost::program_options::options_description& opts);

// The checkpoint at `path`, else the shipped model when it exists, else a randomly
// initialised network of `variant`; `description` says which.
FisherPoserNetwork LoadModelOrRandom(const std::string& path, ModelVariant variant, std::string* description);

}  // namespace fisherposer::cli
