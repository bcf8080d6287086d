// fuzz_table.cpp: libFuzzer harness of the C++ table reader (scripts/test_cpp.sh runs it for a bounded time).
//
//   clang++ -std=c++17 -g -O1 -ffp-contract=off -fsanitize=fuzzer,address,undefined -Iruntime/include \
//           runtime/fuzz/fuzz_table.cpp -o fuzz_table
//   ./fuzz_table -max_total_time=60 WORK_CORPUS runtime/fuzz/corpus
//
// Each input is opened twice by Table::open_bytes: as it is (almost always refused at the checksum), and
// with its length field and CRC-32 made consistent, so that mutations reach the layout, text and data
// checks. Every table that opens is then queried through every lookup entry point: at its bounds, centre
// and nodes, just outside, at NaN/inf, at coordinates taken from the input's last bytes, with and without
// joint angles, over boxes (lookup_min) and over the material axes. Any crash, sanitizer report,
// exception (open_bytes is noexcept) or a lookup breaking its contract (value != 0 with a status that is
// not ok, a NaN or negative v_safe) is a finding. The robot fields of the grid spec (impact/built_for.hpp)
// are read from every table that opens and from the raw input as metadata text, and checked against a robot
// report made of the input's bytes: a read or a check that breaks its contract is a finding too.
#include <impact/built_for.hpp>
#include <impact/franka_force.hpp>
#include <impact/table.hpp>

#include <array>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <string>
#include <string_view>
#include <vector>

namespace {

void require(bool ok) {
  if (!ok) std::abort();  // a contract broken: libFuzzer reports the input
}

void check_result(const impact::Table& t, const impact::Result& r, int channel) {
  if (!r.ok()) {
    require(r.value == 0.0f);
    return;
  }
  if (channel < 0 || channel == t.channel_index("v_safe")) require(std::isfinite(r.value) && r.value >= 0.0f);
}

// Reads the robot fields of `metadata` and checks them against a report made of the input's first bytes.
void built_for(std::string_view metadata, const std::uint8_t* data, std::size_t size) {
  impact::BuiltFor b;
  const impact::BuiltForResult read = impact::read_built_for(metadata, &b);
  require(read.ok() || !read.message.empty());
  if (!read.ok()) return;
  impact::RobotReport report{b.robot, b.payload_mass, 0.0, impact::kFrankaHandF_T_EE};
  std::array<double, 16> T{};
  const bool known = impact::tool_transform(b, &T);
  if (known) report.F_T_EE = T;
  const impact::BuiltForResult same = impact::check_built_for(b, report);
  require(same.ok() == known && !same.message.empty());
  if (size >= 16) {  // another robot: arbitrary doubles (NaN, inf, huge) for the masses and one element
    std::memcpy(&report.m_ee, data, 8);
    std::memcpy(&report.m_load, data + 8, 8);
    report.F_T_EE[data[0] % 16] = report.m_load;
    const impact::BuiltForResult other = impact::check_built_for(b, report);
    require(!other.message.empty());
    if (other.ok()) require(std::fabs(report.m_ee + report.m_load - b.payload_mass) <= impact::kPayloadTolerance);
  }
}

void exercise(const impact::Table& t, const std::uint8_t* data, std::size_t size) {
  if (!t.is_open()) return;
  built_for(t.metadata_json(), data, size);
  const std::size_t d = t.dims();
  require(d >= 1 && d <= impact::Table::kMaxAxes);
  double lo[impact::Table::kMaxAxes], hi[impact::Table::kMaxAxes], mid[impact::Table::kMaxAxes];
  double x[impact::Table::kMaxAxes];
  for (std::size_t a = 0; a < d; ++a) {
    const impact::Axis& ax = t.axes()[a];
    lo[a] = ax.min;
    hi[a] = ax.max;
    mid[a] = ax.kind == impact::AxisKind::Discrete ? static_cast<double>((ax.count - 1) / 2)
                                                   : ax.min + (ax.max - ax.min) * 0.5;
  }
  // Coordinates from the input's tail: arbitrary doubles (NaN, inf, huge, subnormal).
  double tail[impact::Table::kMaxAxes];
  for (std::size_t a = 0; a < d; ++a) {
    tail[a] = 0.0;
    if (size >= 8 * (a + 1)) std::memcpy(&tail[a], data + size - 8 * (a + 1), 8);
  }
  const double specials[] = {std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::infinity(),
                             -std::numeric_limits<double>::infinity(), -1e308, 1e308, -0.0, 0.5};
  const int n_channels = static_cast<int>(t.channels().size());
  std::array<double, 7> q{};
  for (std::size_t j = 0; j < q.size(); ++j) q[j] = j < d ? mid[j] : 0.0;
  auto query = [&](const double* p) {
    for (int c = -1; c < n_channels; ++c) check_result(t, c < 0 ? t.lookup(p) : t.lookup(p, c), c);
    check_result(t, t.lookup_checked(p, q.data(), q.size()), -1);
    check_result(t, t.lookup_checked(p, nullptr, 0), -1);
    check_result(t, t.lookup_min_over_materials(p), -1);
  };
  query(lo);
  query(hi);
  query(mid);
  query(tail);
  for (std::size_t a = 0; a < d; ++a) {
    std::memcpy(x, mid, sizeof(mid));
    for (double s : specials) {
      x[a] = s;
      query(x);
    }
    x[a] = std::nextafter(hi[a], std::numeric_limits<double>::infinity());
    query(x);
    x[a] = std::nextafter(lo[a], -std::numeric_limits<double>::infinity());
    query(x);
    const impact::Axis& ax = t.axes()[a];
    for (std::uint32_t j = 0; j < ax.count && j < 64; ++j) {  // nodes (and the index for discrete axes)
      x[a] = ax.kind == impact::AxisKind::Discrete || ax.count == 1
                 ? static_cast<double>(j) + (ax.kind == impact::AxisKind::Discrete ? 0.0 : ax.min)
                 : ax.min + ((ax.max - ax.min) * static_cast<double>(j)) / static_cast<double>(ax.count - 1);
      query(x);
    }
  }
  // Boxes: the whole table, the tail point to the centre (any order), a degenerate box.
  check_result(t, t.lookup_min(lo, hi), -1);
  check_result(t, t.lookup_min(tail, mid), -1);
  check_result(t, t.lookup_min(mid, tail, q.data(), q.size()), -1);
  check_result(t, t.lookup_min(mid, mid), -1);
  if (t.lookup_min(mid, mid).ok() && t.lookup(mid).ok()) require(t.lookup_min(mid, mid).value <= t.lookup(mid).value);
  std::array<double, 16> pose{};
  pose[12] = tail[0];
  pose[13] = mid[0];
  pose[14] = lo[0];
  check_result(t, t.lookup_pose(pose, tail + 1, d - 1), -1);
  check_result(t, t.lookup_pose(pose, nullptr, 0), -1);
  (void)impact::contact_force_along({tail[0], mid[0], lo[0], 0, 0, 0}, {tail[0], 0.0, -1.0});
  (void)t.metadata_json().size();
  (void)t.label_index(static_cast<int>(d) - 1, "foam");
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  built_for(std::string_view(reinterpret_cast<const char*>(data), size), data, size);  // the input as metadata
  {
    impact::Table t;
    std::string why;
    t.open_bytes(std::vector<std::uint8_t>(data, data + size), &why);
    exercise(t, data, size);
  }
  if (size >= 52 && std::memcmp(data, "IMPTABLE", 8) == 0) {
    std::vector<std::uint8_t> b(data, data + size);
    const std::uint64_t len = size;
    std::memcpy(b.data() + 16, &len, 8);
    const std::uint32_t crc = impact::detail::crc32(b.data(), size - 4);
    std::memcpy(b.data() + size - 4, &crc, 4);
    impact::Table t;
    std::string why;
    const impact::OpenStatus s = t.open_bytes(std::move(b), &why);
    require(s == impact::OpenStatus::Ok ? t.is_open() : !t.is_open() && !why.empty());
    exercise(t, data, size);
  }
  return 0;
}
