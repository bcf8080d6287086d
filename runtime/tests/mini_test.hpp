// mini_test.hpp: the few GoogleTest macros the runtime tests use, for machines without GoogleTest.
// Used only when CMake's find_package(GTest) fails; the tests are written against GoogleTest.
#pragma once

#include <cmath>
#include <functional>
#include <iostream>
#include <string>
#include <vector>

namespace mini_test {
struct Case {
  std::string name;
  std::function<void()> body;
};
inline std::vector<Case>& registry() {
  static std::vector<Case> cases;
  return cases;
}
inline int& failures() {
  static int n = 0;
  return n;
}
struct Register {
  Register(const char* suite, const char* name, std::function<void()> body) {
    registry().push_back({std::string(suite) + "." + name, std::move(body)});
  }
};
struct Fatal {};
inline void report(const char* file, int line, const std::string& what) {
  ++failures();
  std::cerr << file << ":" << line << ": failure: " << what << "\n";
}
}  // namespace mini_test

#define TEST(suite, name)                                                                  \
  static void suite##_##name##_body();                                                     \
  static mini_test::Register suite##_##name##_reg(#suite, #name, &suite##_##name##_body); \
  static void suite##_##name##_body()

#define MT_CHECK(cond, text, fatal)                                 \
  do {                                                              \
    if (!(cond)) {                                                  \
      mini_test::report(__FILE__, __LINE__, text);                  \
      if (fatal) throw mini_test::Fatal{};                          \
    }                                                               \
  } while (0)

#define EXPECT_TRUE(c) MT_CHECK((c), #c, false)
#define EXPECT_FALSE(c) MT_CHECK(!(c), "!(" #c ")", false)
#define EXPECT_EQ(a, b) MT_CHECK((a) == (b), #a " == " #b, false)
#define EXPECT_NE(a, b) MT_CHECK((a) != (b), #a " != " #b, false)
#define EXPECT_LE(a, b) MT_CHECK((a) <= (b), #a " <= " #b, false)
#define EXPECT_GE(a, b) MT_CHECK((a) >= (b), #a " >= " #b, false)
#define EXPECT_LT(a, b) MT_CHECK((a) < (b), #a " < " #b, false)
#define EXPECT_GT(a, b) MT_CHECK((a) > (b), #a " > " #b, false)
#define EXPECT_NEAR(a, b, tol) MT_CHECK(std::fabs((a) - (b)) <= (tol), #a " ~ " #b, false)
#define ASSERT_TRUE(c) MT_CHECK((c), #c, true)
#define ASSERT_FALSE(c) MT_CHECK(!(c), "!(" #c ")", true)
#define ASSERT_EQ(a, b) MT_CHECK((a) == (b), #a " == " #b, true)
#define ASSERT_GT(a, b) MT_CHECK((a) > (b), #a " > " #b, true)
#define ADD_FAILURE() (mini_test::report(__FILE__, __LINE__, "explicit failure"), std::cerr)

int main() {
  int failed_cases = 0;
  for (auto& c : mini_test::registry()) {
    const int before = mini_test::failures();
    try {
      c.body();
    } catch (const mini_test::Fatal&) {
    } catch (const std::exception& e) {
      mini_test::report(__FILE__, __LINE__, std::string("exception: ") + e.what());
    }
    const bool ok = mini_test::failures() == before;
    failed_cases += !ok;
    std::cout << (ok ? "[  OK  ] " : "[ FAIL ] ") << c.name << "\n";
  }
  std::cout << mini_test::registry().size() - failed_cases << " of " << mini_test::registry().size()
            << " tests passed\n";
  return failed_cases == 0 ? 0 : 1;
}
