// The --target/--token/TLS flags every client subcommand shares.
#pragma once

#include <boost/program_options.hpp>

#include "client/lib/tracking_client.h"

namespace fisherposer::cli {

void AddConnectionOptions(boost::program_options::options_description& opts,
                          client::ClientOptions* out);

}  // namespace fisherposer::cli
