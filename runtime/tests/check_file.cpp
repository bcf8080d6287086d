// check_file: open table files with the C++ reader and say, one line per file, whether it accepts them.
//
// Usage: check_file FILE...    or    check_file --list LISTFILE (one path per line)
// Output per file:
//   ok <b_lo> <s_lo> <b_mid> <s_mid> <b_hi> <s_hi>   accepted; v_safe lookups at the all-min, all-middle and
//                                                   all-max points (float32 bits in hex, status code)
//   error <open_status> <message>                    refused
// The middle of a regular axis is min + (max - min) * 0.5; of a discrete axis, index (count - 1) / 2.
// Used by tests/test_table_robustness.py to check that the Python and C++ readers refuse the same files.
#include <impact/table.hpp>

#include <cstdio>
#include <cstring>
#include <fstream>
#include <string>
#include <vector>

namespace {

std::uint32_t bits_of(float f) {
  std::uint32_t b;
  std::memcpy(&b, &f, 4);
  return b;
}

void check(const std::string& path) {
  impact::Table t;
  std::string message;
  const impact::OpenStatus s = t.open(path, &message);
  if (s != impact::OpenStatus::Ok) {
    for (char& c : message)
      if (c == '\n' || c == '\r') c = ' ';
    std::printf("error %s %s\n", impact::to_string(s), message.c_str());
    return;
  }
  std::vector<double> lo, mid, hi;
  for (const impact::Axis& a : t.axes()) {
    lo.push_back(a.min);
    hi.push_back(a.max);
    mid.push_back(a.kind == impact::AxisKind::Discrete ? static_cast<double>((a.count - 1) / 2)
                                                       : a.min + (a.max - a.min) * 0.5);
  }
  std::printf("ok");
  for (const auto* x : {&lo, &mid, &hi}) {
    const impact::Result r = t.lookup(x->data());
    std::printf(" %08x %d", bits_of(r.value), static_cast<int>(r.status));
  }
  std::printf("\n");
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: %s FILE... | --list LISTFILE\n", argv[0]);
    return 2;
  }
  if (std::strcmp(argv[1], "--list") == 0) {
    if (argc != 3) {
      std::fprintf(stderr, "usage: %s --list LISTFILE\n", argv[0]);
      return 2;
    }
    std::ifstream in(argv[2]);
    if (!in) {
      std::fprintf(stderr, "cannot read %s\n", argv[2]);
      return 2;
    }
    for (std::string line; std::getline(in, line);)
      if (!line.empty()) check(line);
    return 0;
  }
  for (int i = 1; i < argc; ++i) check(argv[i]);
  return 0;
}
