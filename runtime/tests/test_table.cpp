// Tests of impact/table.hpp against the vectors written by the Python reader
// (runtime/tests/write_vectors.py): bit-for-bit float32 answers and statuses,
// refusal of damaged files, no allocation in lookups.
#include <impact/table.hpp>

#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <new>
#include <sstream>
#include <string>
#include <vector>

#ifdef IMPACT_MINI_TEST
#include "mini_test.hpp"
#else
#include <gtest/gtest.h>
#endif

// Count heap allocations, to prove that lookups make none. (GCC warns that free() meets memory from
// operator new; in a replacement operator new that uses malloc this is the intended pairing.)
#if defined(__GNUC__) && !defined(__clang__) && __GNUC__ >= 11
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"
#endif
static std::atomic<long> g_allocations{0};
void* operator new(std::size_t n) {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  if (void* p = std::malloc(n ? n : 1)) return p;
  throw std::bad_alloc();
}
void operator delete(void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }

namespace {

std::string vectors_dir() {
  const char* dir = std::getenv("IMPACT_TEST_VECTORS");
  return dir ? std::string(dir) : std::string(IMPACT_TEST_VECTORS_DEFAULT);
}

std::vector<std::vector<std::string>> manifest() {
  std::ifstream in(vectors_dir() + "/manifest.txt");
  std::vector<std::vector<std::string>> rows;
  std::string line;
  while (std::getline(in, line)) {
    std::istringstream ss(line);
    std::vector<std::string> row;
    for (std::string w; ss >> w;) row.push_back(w);
    if (!row.empty()) rows.push_back(row);
  }
  return rows;
}

double hex_double(const std::string& s) { return std::strtod(s.c_str(), nullptr); }

std::uint32_t bits_of(float f) {
  std::uint32_t b;
  std::memcpy(&b, &f, 4);
  return b;
}

std::vector<std::uint8_t> read_bytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::vector<std::uint8_t>((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

impact::Table open_or_fail(const std::string& name) {
  impact::Table t;
  std::string message;
  const auto s = t.open(vectors_dir() + "/" + name, &message);
  if (s != impact::OpenStatus::Ok) std::cerr << "cannot open " << name << ": " << message << "\n";
  return t;
}

}  // namespace

TEST(Vectors, ManifestIsThere) {
  const auto rows = manifest();
  ASSERT_GT(rows.size(), 10u);  // written by scripts/test_cpp.sh through write_vectors.py
}

TEST(Vectors, LookupsMatchPythonBitForBit) {
  int sets = 0;
  for (const auto& row : manifest()) {
    if (row[0] != "lookup") continue;
    ++sets;
    const impact::Table t = open_or_fail(row[1]);
    ASSERT_TRUE(t.is_open());
    const int channel = t.channel_index(row[2]);
    ASSERT_TRUE(channel >= 0);
    std::ifstream in(vectors_dir() + "/" + row[3]);
    std::size_t n = 0, d = 0;
    in >> n >> d;
    ASSERT_EQ(d, t.dims());
    std::size_t mismatches = 0, ok = 0, checked = 0;
    std::vector<double> x(d);
    for (std::size_t i = 0; i < n; ++i) {
      std::string tok;
      for (std::size_t a = 0; a < d; ++a) {
        in >> tok;
        x[a] = hex_double(tok);
      }
      std::string bits_hex;
      int status = 0;
      in >> bits_hex >> status;
      const auto expected_bits = static_cast<std::uint32_t>(std::stoul(bits_hex, nullptr, 16));
      const impact::Result r = t.lookup(x.data(), channel);
      ++checked;
      ok += r.ok();
      if (bits_of(r.value) != expected_bits || static_cast<int>(r.status) != status) {
        if (mismatches < 5)
          std::cerr << row[3] << " line " << i + 2 << ": C++ " << r.value << " (" << std::hex << bits_of(r.value)
                    << std::dec << ") status " << static_cast<int>(r.status) << ", Python bits " << bits_hex
                    << " status " << status << "\n";
        ++mismatches;
      }
    }
    EXPECT_EQ(checked, n);
    EXPECT_EQ(mismatches, 0u);
    EXPECT_GT(ok, n / 2);  // most vectors are valid queries, not only error statuses
  }
  EXPECT_GE(sets, 5);
}

TEST(Vectors, PoseLookupsMatchPythonBitForBit) {
  int sets = 0;
  for (const auto& row : manifest()) {
    if (row[0] != "pose") continue;
    ++sets;
    const impact::Table t = open_or_fail(row[1]);
    ASSERT_TRUE(t.is_open());
    std::ifstream in(vectors_dir() + "/" + row[2]);
    std::size_t n = 0, n_other = 0;
    in >> n >> n_other;
    std::size_t mismatches = 0;
    for (std::size_t i = 0; i < n; ++i) {
      std::array<double, 16> T{};
      std::vector<double> other(n_other);
      std::string tok;
      for (auto& v : T) {
        in >> tok;
        v = hex_double(tok);
      }
      for (auto& v : other) {
        in >> tok;
        v = hex_double(tok);
      }
      std::string bits_hex;
      int status = 0;
      in >> bits_hex >> status;
      const impact::Result r = t.lookup_pose(T, other.data(), other.size());
      if (bits_of(r.value) != std::stoul(bits_hex, nullptr, 16) || static_cast<int>(r.status) != status) ++mismatches;
    }
    EXPECT_GT(n, 100u);
    EXPECT_EQ(mismatches, 0u);
  }
  EXPECT_EQ(sets, 2);
}

// Posture-checked lookups (Table::lookup_checked) against Python's Table.lookup_checked: the same value
// bits and status for every query, with measured joint angles inside, outside and at the tolerance, NaN/inf
// angles, and a table without posture data (every answer that would be ok is posture_unavailable).
TEST(Vectors, PostureCheckedLookupsMatchPythonBitForBit) {
  int sets = 0;
  for (const auto& row : manifest()) {
    if (row[0] != "checked") continue;
    ++sets;
    const impact::Table t = open_or_fail(row[1]);
    ASSERT_TRUE(t.is_open());
    std::ifstream in(vectors_dir() + "/" + row[2]);
    std::size_t n = 0, d = 0, nq = 0;
    in >> n >> d >> nq;
    ASSERT_EQ(d, t.dims());
    std::vector<double> x(d), q(nq);
    std::size_t mismatches = 0, ok = 0, refused_posture = 0, not_finite = 0;
    for (std::size_t i = 0; i < n; ++i) {
      std::string tok;
      for (auto& v : x) { in >> tok; v = hex_double(tok); }
      for (auto& v : q) { in >> tok; v = hex_double(tok); }
      std::string bits_hex;
      int status = 0;
      in >> bits_hex >> status;
      const impact::Result r = t.lookup_checked(x.data(), q.data(), q.size());
      ok += r.ok();
      refused_posture += r.status == impact::Status::PostureMismatch || r.status == impact::Status::PostureUnavailable;
      not_finite += r.status == impact::Status::NotFinite;
      if (bits_of(r.value) != std::stoul(bits_hex, nullptr, 16) || static_cast<int>(r.status) != status) {
        if (mismatches < 5)
          std::cerr << row[2] << " line " << i + 2 << ": C++ status " << static_cast<int>(r.status) << " bits "
                    << std::hex << bits_of(r.value) << std::dec << ", Python " << bits_hex << " " << status << "\n";
        ++mismatches;
      }
      if (r.ok()) {
        // an accepted posture answers exactly the unchecked lookup; a refused one answers 0
        EXPECT_EQ(bits_of(r.value), bits_of(t.lookup(x.data()).value));
      } else {
        EXPECT_EQ(r.value, 0.0f);
      }
    }
    EXPECT_GT(n, 1000u);
    EXPECT_EQ(mismatches, 0u);
    EXPECT_GT(refused_posture, n / 4);
    if (t.has_posture()) {
      EXPECT_GT(ok, n / 10);  // postures inside the tolerance are accepted
      EXPECT_GT(not_finite, 10u);
    } else {
      EXPECT_EQ(ok, 0u);  // no posture data: never ok
    }
  }
  EXPECT_EQ(sets, 3);
}

TEST(Table, PostureCheckedLookupRefusesShortOrMissingAngles) {
  const impact::Table t = open_or_fail("posture.imptab");
  ASSERT_TRUE(t.is_open());
  ASSERT_TRUE(t.has_posture());
  static_assert(noexcept(t.lookup_checked(nullptr, nullptr, 0)), "lookup_checked must be noexcept");
  const double x[4] = {0.3, -0.2, 0.1, 0.0};  // a node: qhat is the node's stored posture exactly
  std::vector<double> q(7);
  for (int j = 0; j < 7; ++j)
    q[static_cast<std::size_t>(j)] = t.float_channel(t.channel_index("q_node_" + std::to_string(j)))[0];
  EXPECT_EQ(t.lookup_checked(x, q.data(), 7).status, impact::Status::Ok);
  EXPECT_EQ(t.lookup_checked(x, q.data(), 7).value, t.lookup(x).value);
  EXPECT_EQ(t.lookup_checked(x, q.data(), 6).status, impact::Status::BadQuery);  // joint 6 is checked
  EXPECT_EQ(t.lookup_checked(x, nullptr, 7).status, impact::Status::BadQuery);
  const float tol = t.float_channel(t.channel_index("posture_tolerance"))[0];
  q[4] += 1.5 * static_cast<double>(tol);  // one joint beyond the tolerance of the corner (x is a node...)
  EXPECT_EQ(t.lookup_checked(x, q.data(), 7).status, impact::Status::PostureMismatch);
  EXPECT_EQ(t.lookup_checked(x, q.data(), 7).value, 0.0f);
  const impact::Table closed;
  EXPECT_EQ(closed.lookup_checked(x, q.data(), 7).status, impact::Status::NotOpen);
  const long before = g_allocations.load();
  float sum = 0.0f;
  q[4] -= 1.5 * static_cast<double>(tol);
  for (int i = 0; i < 5000; ++i) sum += t.lookup_checked(x, q.data(), 7).value;
  EXPECT_EQ(g_allocations.load() - before, 0);
  EXPECT_GT(sum, 0.0f);
}

TEST(Refusal, DamagedFilesFromPythonAreRefusedWithTheirStatus) {
  int cases = 0;
  for (const auto& row : manifest()) {
    if (row[0] != "refuse") continue;
    ++cases;
    impact::Table t;
    std::string message;
    const auto s = t.open(vectors_dir() + "/" + row[1], &message);
    EXPECT_EQ(std::string(impact::to_string(s)), row[2]);
    EXPECT_FALSE(t.is_open());
    EXPECT_FALSE(message.empty());
    EXPECT_EQ(t.lookup(std::vector<double>(4, 0.5).data()).status, impact::Status::NotOpen);
  }
  EXPECT_GE(cases, 9);
}

TEST(Refusal, EveryFlippedBitAndEveryTruncationIsRefused) {
  const auto good = read_bytes(vectors_dir() + "/cont4.imptab");
  ASSERT_GT(good.size(), 1000u);
  impact::Table t;
  ASSERT_EQ(t.open_bytes(good), impact::OpenStatus::Ok);
  for (std::size_t i = 0; i < good.size(); i += 3) {
    auto bad = good;
    bad[i] ^= static_cast<std::uint8_t>(1u << (i % 8));
    impact::Table u;
    const auto s = u.open_bytes(bad);
    EXPECT_NE(s, impact::OpenStatus::Ok);
    if (i >= 24 && i < good.size() - 4) {
      EXPECT_EQ(s, impact::OpenStatus::BadChecksum);
    }
  }
  for (std::size_t n = 0; n < good.size(); n += 5) {
    impact::Table u;
    EXPECT_EQ(u.open_bytes(std::vector<std::uint8_t>(good.begin(), good.begin() + static_cast<long>(n))),
              impact::OpenStatus::Truncated);
  }
}

TEST(Refusal, WrongVersionWithAValidChecksumIsRefused) {
  auto bytes = read_bytes(vectors_dir() + "/cont4.imptab");
  const std::uint32_t version = 2;
  std::memcpy(bytes.data() + 8, &version, 4);
  const std::uint32_t crc = impact::detail::crc32(bytes.data(), bytes.size() - 4);
  std::memcpy(bytes.data() + bytes.size() - 4, &crc, 4);
  impact::Table t;
  std::string message;
  EXPECT_EQ(t.open_bytes(bytes, &message), impact::OpenStatus::BadVersion);
  EXPECT_TRUE(message.find("version 2") != std::string::npos);
}

TEST(Refusal, AFailedOpenClosesAnOpenTable) {
  impact::Table t = open_or_fail("cont4.imptab");
  ASSERT_TRUE(t.is_open());
  EXPECT_EQ(t.open(vectors_dir() + "/wrong_magic.imptab"), impact::OpenStatus::BadMagic);
  EXPECT_FALSE(t.is_open());
  std::string message;
  EXPECT_EQ(t.open(vectors_dir(), &message), impact::OpenStatus::IoError);  // a folder
  EXPECT_TRUE(message.find("not a readable file") != std::string::npos);
}

TEST(Crc, MatchesTheStandardCheckValue) {
  const char* text = "123456789";  // CRC-32 check value of the IEEE polynomial
  EXPECT_EQ(impact::detail::crc32(reinterpret_cast<const std::uint8_t*>(text), 9), 0xCBF43926u);
}

TEST(Table, DescribesItself) {
  const impact::Table t = open_or_fail("mixed.imptab");
  ASSERT_TRUE(t.is_open());
  ASSERT_EQ(t.dims(), 4u);
  EXPECT_EQ(t.axes()[3].kind, impact::AxisKind::Discrete);
  EXPECT_EQ(t.label_index(3, "sponge"), 1);
  EXPECT_EQ(t.label_index(3, "steel"), -1);
  EXPECT_EQ(t.axes()[1].count, 1u);
  EXPECT_EQ(t.axis_index("z"), 2);
  EXPECT_EQ(t.channel_index("nope"), -1);
  EXPECT_TRUE(t.metadata_json().find("\"test_vectors\":\"mixed\"") != std::string::npos);
  const impact::Table c = open_or_fail("cont4.imptab");
  EXPECT_EQ(c.margin(), 0.0123);
}

TEST(Table, BadQueriesReturnAStatusNotANumber) {
  const impact::Table t = open_or_fail("cont4.imptab");
  ASSERT_TRUE(t.is_open());
  const double x[4] = {0.5, 0.0, 0.3, 2000.0};
  EXPECT_EQ(t.lookup(x, -1).status, impact::Status::BadQuery);
  EXPECT_EQ(t.lookup(x, t.channel_index("status")).status, impact::Status::BadQuery);  // codes are not interpolated
  std::array<double, 16> T{};
  T[12] = 0.5; T[13] = 0.0; T[14] = 0.3;
  EXPECT_EQ(t.lookup_pose(T, nullptr, 0).status, impact::Status::BadQuery);  // stiffness missing
  const double k = 2000.0;
  EXPECT_EQ(t.lookup_pose(T, &k, 1).status, t.lookup(x).status);
  EXPECT_EQ(t.lookup_pose(T, &k, 1).value, t.lookup(x).value);
  const impact::Table closed;
  EXPECT_EQ(closed.lookup(x).status, impact::Status::NotOpen);
  EXPECT_EQ(closed.lookup(x).value, 0.0f);
}

TEST(Table, LookupsAllocateNothingAndAreNoexcept) {
  const impact::Table t = open_or_fail("cont4.imptab");
  ASSERT_TRUE(t.is_open());
  static_assert(noexcept(t.lookup(static_cast<const double*>(nullptr))), "lookup must be noexcept");
  static_assert(noexcept(t.lookup_pose(std::array<double, 16>{}, nullptr, 0)), "lookup_pose must be noexcept");
  double x[4];
  std::array<double, 16> T{};
  float sum = 0.0f;
  const long before = g_allocations.load();
  for (int i = 0; i < 20000; ++i) {
    x[0] = 0.3 + 0.4 * (i % 97) / 96.0;
    x[1] = -0.35 + 0.7 * (i % 89) / 88.0;  // partly out of range
    x[2] = 0.1 + 0.4 * (i % 83) / 82.0;
    x[3] = 500.0 + 4500.0 * (i % 79) / 78.0;
    sum += t.lookup(x).value;
    T[12] = x[0]; T[13] = x[1]; T[14] = x[2];
    sum += t.lookup_pose(T, &x[3], 1).value;
  }
  EXPECT_EQ(g_allocations.load() - before, 0);
  EXPECT_GT(sum, 0.0f);
}

#ifndef IMPACT_MINI_TEST
int main(int argc, char** argv) {
  ::testing::InitGoogleTest(&argc, argv);
  return RUN_ALL_TESTS();
}
#endif
