// flockd-capture: prints a radio capture (JSON lines, docs/capture.md) with every packet
// decoded, one exchange per line.
//   flockd-capture capture.jsonl
//   flockd-capture - < capture.jsonl

#include <fstream>
#include <iostream>
#include <string>

#include "crtp/capture.hpp"

int main(int argc, char** argv) {
  constexpr int kUsageExit = 64;    // sysexits.h EX_USAGE
  constexpr int kNoInputExit = 66;  // EX_NOINPUT
  constexpr int kDataErrExit = 65;  // EX_DATAERR
  if (argc != 2 || std::string(argv[1]) == "--help") {
    std::cerr << "usage: flockd-capture FILE   (FILE '-' reads standard input)\n";
    return argc == 2 ? 0 : kUsageExit;
  }
  const std::string path = argv[1];
  std::ifstream file;
  if (path != "-") {
    file.open(path);
    if (!file) {
      std::cerr << "flockd-capture: cannot read " << path << '\n';
      return kNoInputExit;
    }
  }
  std::istream& in = path == "-" ? std::cin : file;
  const auto summary = flockd::crtp::pretty_print_capture(in, std::cout);
  if (summary.bad_lines > 0) {
    std::cerr << "flockd-capture: " << summary.bad_lines << " of " << summary.lines
              << " lines are not capture records\n";
    return kDataErrExit;
  }
  return 0;
}
