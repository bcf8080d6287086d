// Hostile table files against impact/table.hpp (issue 9, items 9-11): an axis whose width overflows,
// counts far beyond the file's size, allocation failures, text that is not UTF-8 or not strict JSON.
// Files are the Python-written vectors with a few bytes changed and the CRC-32 recomputed.
#include <impact/table.hpp>

#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iterator>
#include <new>
#include <utility>
#include <string>
#include <vector>

#ifdef IMPACT_MINI_TEST
#include "mini_test.hpp"
#else
#include <gtest/gtest.h>
#endif

// Allocation probe: the largest single request, and an optional failure of the n-th allocation from now.
#if defined(__GNUC__) && !defined(__clang__) && __GNUC__ >= 11
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"
#endif
static std::atomic<std::size_t> g_largest{0};
static std::atomic<long> g_fail_countdown{-1};  // -1: never fail; n >= 0: the allocation after n more fails
void* operator new(std::size_t n) {
  std::size_t prev = g_largest.load();
  while (n > prev && !g_largest.compare_exchange_weak(prev, n)) {
  }
  const long c = g_fail_countdown.load();
  if (c >= 0) {
    g_fail_countdown.store(c - 1);
    if (c == 0) throw std::bad_alloc();
  }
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

std::vector<std::uint8_t> read_bytes(const std::string& name) {
  std::ifstream in(vectors_dir() + "/" + name, std::ios::binary);
  return std::vector<std::uint8_t>((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

void fix_crc(std::vector<std::uint8_t>& b) {
  const std::uint32_t crc = impact::detail::crc32(b.data(), b.size() - 4);
  std::memcpy(b.data() + b.size() - 4, &crc, 4);
}

// Offset of the first occurrence of `needle` in `b`.
std::size_t find(const std::vector<std::uint8_t>& b, const std::string& needle) {
  for (std::size_t i = 0; i + needle.size() <= b.size(); ++i)
    if (std::memcmp(b.data() + i, needle.data(), needle.size()) == 0) return i;
  return std::string::npos;
}

}  // namespace

TEST(Robustness, AnAxisWhoseWidthOverflowsIsRefused) {
  // cont4's first axis: "x" "m" kind, pad, count at 48 + 3 + 3, then min and max (f64). Old reader: accepted,
  // and a lookup at x = max computed (max - min) = inf, u = NaN, cast NaN to an integer: SEGV under ASan.
  auto b = read_bytes("cont4.imptab");
  ASSERT_GT(b.size(), 1000u);
  ASSERT_EQ(std::memcmp(b.data() + 48, "\x01\x00x\x01\x00m", 6), 0);
  const double lo = -1e308, hi = 1e308;
  std::memcpy(b.data() + 62, &lo, 8);
  std::memcpy(b.data() + 70, &hi, 8);
  fix_crc(b);
  impact::Table t;
  std::string why;
  EXPECT_EQ(t.open_bytes(b, &why), impact::OpenStatus::BadLayout);
  EXPECT_NE(why.find("overflows"), std::string::npos) << why;
  EXPECT_FALSE(t.is_open());
  const double x[4] = {hi, 0.0, 0.3, 2000.0};
  EXPECT_EQ(t.lookup(x).status, impact::Status::NotOpen);
}

TEST(Robustness, DegenerateSpacingIsRefused) {
  auto b = read_bytes("cont4.imptab");  // x has 9 nodes: squeeze them into 2 ulp of 1.0
  const double lo = 1.0, hi = std::nextafter(std::nextafter(1.0, 2.0), 2.0);
  std::memcpy(b.data() + 62, &lo, 8);
  std::memcpy(b.data() + 70, &hi, 8);
  fix_crc(b);
  impact::Table t;
  std::string why;
  EXPECT_EQ(t.open_bytes(b, &why), impact::OpenStatus::BadLayout);
  EXPECT_NE(why.find("degenerate spacing"), std::string::npos) << why;
}

TEST(Robustness, AHugeChannelCountIsRefusedBeforeAnythingIsAllocated) {
  auto b = read_bytes("mixed.imptab");
  ASSERT_GT(b.size(), 500u);
  ASSERT_LT(b.size(), 3000u);
  const std::uint32_t n_channels = 1u << 25;  // the old reader allocated 2^25 Channel records (2.9 GB) first
  std::memcpy(b.data() + 28, &n_channels, 4);
  fix_crc(b);
  impact::Table t;
  std::string why;
  g_largest.store(0);
  EXPECT_EQ(t.open_bytes(b, &why), impact::OpenStatus::BadLayout);
  EXPECT_NE(why.find("channel count field is corrupt"), std::string::npos) << why;
  EXPECT_LT(g_largest.load(), 4 * b.size());  // nothing larger than the file itself, a few times over
}

TEST(Robustness, AHugeLabelCountIsRefusedBeforeAnythingIsAllocated) {
  auto b = read_bytes("mixed.imptab");
  const std::size_t at = find(b, std::string("\x08\x00material\x00\x00\x01", 13));
  ASSERT_NE(at, std::string::npos);
  const std::uint32_t count = 0xFFFFFFF0u;
  std::memcpy(b.data() + at + 13 + 3, &count, 4);
  fix_crc(b);
  impact::Table t;
  std::string why;
  g_largest.store(0);
  EXPECT_EQ(t.open_bytes(b, &why), impact::OpenStatus::BadLayout);
  EXPECT_LT(g_largest.load(), 4 * b.size()) << why;
}

TEST(Robustness, AnAllocationFailureAnywhereInOpenIsReturnedNotThrown) {
  const auto good = read_bytes("cont4.imptab");
  int failed = 0;
  for (long k = 0; k < 10000; ++k) {
    impact::Table t;
    std::string why;
    std::vector<std::uint8_t> copy = good;
    g_fail_countdown.store(k);  // the k-th allocation inside open_bytes throws std::bad_alloc
    const impact::OpenStatus s = t.open_bytes(std::move(copy), &why);  // noexcept: a throw would terminate
    const bool fired = g_fail_countdown.load() < 0;
    g_fail_countdown.store(-1);
    if (!fired) {  // fewer than k allocations: open completed
      EXPECT_EQ(s, impact::OpenStatus::Ok);
      break;
    }
    ++failed;
    EXPECT_EQ(s, impact::OpenStatus::OutOfMemory) << k << ": " << why;
    EXPECT_FALSE(t.is_open());
  }
  EXPECT_GT(failed, 10);  // open allocates for records, names, channels, lookup tables
  static_assert(noexcept(std::declval<impact::Table&>().open_bytes(std::declval<std::vector<std::uint8_t>>(), nullptr,
                                                                   std::declval<const std::string&>())),
                "open_bytes must not throw");
  static_assert(noexcept(std::declval<impact::Table&>().open(std::declval<const std::string&>(), nullptr)),
                "open must not throw");
}

TEST(Robustness, NamesThatAreNotUtf8AreRefused) {
  auto b = read_bytes("mixed.imptab");
  const std::size_t at = find(b, "sponge");
  ASSERT_NE(at, std::string::npos);
  b[at + 2] = 0xC0;  // an overlong form's lead byte
  fix_crc(b);
  impact::Table t;
  std::string why;
  EXPECT_EQ(t.open_bytes(b, &why), impact::OpenStatus::BadLayout);
  EXPECT_NE(why.find("not UTF-8"), std::string::npos) << why;
}

TEST(Robustness, MetadataMustBeAStrictJsonObject) {
  using impact::detail::check_metadata;
  using impact::detail::JsonError;
  auto check = [](const std::string& s) {
    return check_metadata(reinterpret_cast<const std::uint8_t*>(s.data()), s.size());
  };
  EXPECT_EQ(check(""), JsonError::None);
  EXPECT_EQ(check("{}"), JsonError::None);
  EXPECT_EQ(check(" {\"a\" : [1, -2.5e-3, true, false, null, \"\\u00e9\\n\"], \"b\": {}} "), JsonError::None);
  EXPECT_EQ(check("{\"a\":1e-400}"), JsonError::None);  // rounds to 0, as Python's float()
  EXPECT_EQ(check("{\"a\":1.7976931348623157e308}"), JsonError::None);
  EXPECT_EQ(check("{\"a\":1.7976931348623159e308}"), JsonError::NumberOverflow);  // rounds to inf
  EXPECT_EQ(check("{\"a\":1e400}"), JsonError::NumberOverflow);
  EXPECT_EQ(check("{\"a\":" + std::string(400, '9') + "}"), JsonError::NumberOverflow);
  EXPECT_EQ(check("{\"a\":NaN}"), JsonError::Syntax);
  EXPECT_EQ(check("{\"a\":-Infinity}"), JsonError::Syntax);
  EXPECT_EQ(check("{\"a\":1,}"), JsonError::Syntax);
  EXPECT_EQ(check("{\"a\":01}"), JsonError::Syntax);
  EXPECT_EQ(check("{\"a\":\"\x01\"}"), JsonError::Syntax);
  EXPECT_EQ(check("{\"a\":\"\xff\"}"), JsonError::NotUtf8);
  EXPECT_EQ(check("\xef\xbb\xbf{}"), JsonError::Syntax);  // a BOM is not JSON whitespace
  EXPECT_EQ(check("[1]"), JsonError::NotObject);
  EXPECT_EQ(check("   "), JsonError::Syntax);
  const std::string deep64 = "{\"a\":" + std::string(63, '[') + std::string(63, ']') + "}";
  const std::string deep65 = "{\"a\":" + std::string(64, '[') + std::string(64, ']') + "}";
  EXPECT_EQ(check(deep64), JsonError::None);
  EXPECT_EQ(check(deep65), JsonError::TooDeep);
  EXPECT_EQ(check(std::string(100000, '[')), JsonError::TooDeep);  // no recursion: no stack overflow
  EXPECT_EQ(check("{\"a\":" + std::string(100000, '[')), JsonError::TooDeep);
  EXPECT_EQ(check("{\"a\":{\"a\":{}}}"), JsonError::None);
}

TEST(Robustness, ACorruptLengthFieldIsNamedAsSuch) {
  auto b = read_bytes("cont4.imptab");
  b[20] ^= 0x01;  // file_len + 2^32, checksum not recomputed
  impact::Table t;
  std::string why;
  EXPECT_EQ(t.open_bytes(b, &why), impact::OpenStatus::BadChecksum);
  EXPECT_NE(why.find("length field of the header is corrupt"), std::string::npos) << why;
  EXPECT_EQ(why.find("truncated"), std::string::npos) << why;
}

#ifndef IMPACT_MINI_TEST
int main(int argc, char** argv) {
  ::testing::InitGoogleTest(&argc, argv);
  return RUN_ALL_TESTS();
}
#endif
