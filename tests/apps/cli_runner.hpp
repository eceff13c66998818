#pragma once
// Runs build/lidar-denoise as users do: a real process, its exit code, its output.

#include <sys/wait.h>

#include <array>
#include <cstdio>
#include <filesystem>
#include <string>

namespace {

struct Result {
  int exit_code = -1;
  std::string out;  // stdout and stderr together
};

/// Runs a shell command line, e.g. a script that runs the CLI.
Result run_command(const std::string& command) {
  Result result;
  FILE* pipe = popen(command.c_str(), "r");
  if (pipe == nullptr) return result;
  std::array<char, 4096> buffer{};
  while (std::fgets(buffer.data(), buffer.size(), pipe) != nullptr) result.out += buffer.data();
  const int status = pclose(pipe);
  result.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return result;
}

/// Runs the CLI; `with_stderr` folds stderr into `out`, otherwise stderr is discarded (JSON
/// on stdout must parse on its own).
Result run(const std::string& arguments, bool with_stderr) {
  return run_command(std::string(LDN_CLI_PATH) + " " + arguments +
                     (with_stderr ? " 2>&1" : " 2>/dev/null"));
}

/// `p` in single quotes, one shell word. Built piece by piece: GCC 12's -Wrestrict misreads
/// the chain "'" + p + "'".
inline std::string quoted(const std::filesystem::path& p) {
  std::string out(1, '\'');
  out += p.native();
  out += '\'';
  return out;
}

}  // namespace
