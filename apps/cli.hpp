#pragma once
// The CLI as a library (ldn_cli): main.cpp is only its entry point, and tests link the same
// commands the binary runs.

namespace ldn::apps {

/// Parses argv, runs the chosen subcommand and returns the process's exit status: 0, or
/// non-zero after one clear line on stderr (bad input) or CLI11's usage message.
int run_cli(int argc, char** argv);

}  // namespace ldn::apps
