#pragma once

namespace citymatch {

// The citymatch command line: parses argv, runs the subcommand and returns
// the exit status. Throws Error for bad input (main reports it).
int RunCli(int argc, char** argv);

}  // namespace citymatch
