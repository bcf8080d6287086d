// Tests of impact/rls.hpp: recursive estimate equals batch least squares (computed by numpy
// in write_vectors.py), recovers an exact material, handles degenerate data.
#include <impact/rls.hpp>

#include <cmath>
#include <cstdlib>
#include <fstream>
#include <string>
#include <vector>

#ifdef IMPACT_MINI_TEST
#include "mini_test.hpp"
#else
#include <gtest/gtest.h>
#endif

namespace {
std::string vectors_dir() {
  const char* dir = std::getenv("IMPACT_TEST_VECTORS");
  return dir ? std::string(dir) : std::string(IMPACT_TEST_VECTORS_DEFAULT);
}
double hex_double(const std::string& s) { return std::strtod(s.c_str(), nullptr); }
}  // namespace

TEST(Rls, MatchesBatchLeastSquaresAtEveryCheckpoint) {
  std::ifstream in(vectors_dir() + "/rls.vectors");
  ASSERT_TRUE(in.good());
  std::size_t n = 0, n_check = 0;
  std::string lam_hex;
  in >> n >> lam_hex >> n_check;
  ASSERT_GT(n, 100u);
  std::vector<double> z(n), zd(n), f(n);
  std::string a, b, c;
  for (std::size_t i = 0; i < n; ++i) {
    in >> a >> b >> c;
    z[i] = hex_double(a);
    zd[i] = hex_double(b);
    f[i] = hex_double(c);
  }
  impact::RecursiveLeastSquares rls(hex_double(lam_hex));
  std::size_t fed = 0;
  for (std::size_t k = 0; k < n_check; ++k) {
    std::size_t m = 0;
    in >> m >> a >> b;
    const double k_batch = hex_double(a), d_batch = hex_double(b);
    while (fed < m) {
      ASSERT_TRUE(rls.add(z[fed], zd[fed], f[fed]));
      ++fed;
    }
    const impact::MaterialEstimate e = rls.estimate();
    ASSERT_TRUE(e.valid);
    EXPECT_EQ(rls.count(), m);
    EXPECT_NEAR(e.stiffness, k_batch, 1e-7 * std::fabs(k_batch) + 1e-9);
    EXPECT_NEAR(e.damping, d_batch, 1e-7 * std::fabs(d_batch) + 1e-6);
  }
  // with 2000 samples the estimate is near the truth (2400 N/m, 18 N s/m)
  EXPECT_NEAR(rls.estimate().stiffness, 2400.0, 50.0);
  EXPECT_NEAR(rls.estimate().damping, 18.0, 2.0);
}

TEST(Rls, RecoversAnExactKelvinVoigtMaterial) {
  impact::RecursiveLeastSquares rls;
  const double k = 3100.0, d = 27.5;
  for (int i = 0; i < 500; ++i) {
    const double t = i * 1e-3;
    const double z = 0.003 * std::sin(9.0 * t) + 0.004, zd = 0.027 * std::cos(9.0 * t);
    rls.add(z, zd, k * z + d * zd);
  }
  const auto e = rls.estimate();
  ASSERT_TRUE(e.valid);
  EXPECT_NEAR(e.stiffness, k, 1e-6 * k);
  EXPECT_NEAR(e.damping, d, 1e-6 * d);
}

TEST(Rls, DegenerateDataGivesNoEstimate) {
  impact::RecursiveLeastSquares rls;
  EXPECT_FALSE(rls.estimate().valid);  // no data
  rls.add(0.001, 0.01, 3.0);
  EXPECT_FALSE(rls.estimate().valid);  // one sample: S S^T has rank 1
  for (int i = 0; i < 50; ++i) rls.add(0.001 * i, 0.01 * i, 3.0 * i);  // zd proportional to z
  EXPECT_FALSE(rls.estimate().valid);
  EXPECT_FALSE(rls.add(std::nan(""), 0.0, 1.0));  // ignored
  EXPECT_EQ(rls.count(), 51u);
  rls.reset();
  EXPECT_EQ(rls.count(), 0u);
  EXPECT_EQ(rls.ss()[0], 0.0);
}

TEST(Rls, ForgettingTracksAChangeOfMaterial) {
  impact::RecursiveLeastSquares keep, forget(0.0, 0.99);
  auto feed = [&](double k, double d, int from, int to) {
    for (int i = from; i < to; ++i) {
      const double t = i * 1e-3, z = 0.002 * (1.0 + std::sin(13.0 * t)), zd = 0.026 * std::cos(13.0 * t);
      keep.add(z, zd, k * z + d * zd);
      forget.add(z, zd, k * z + d * zd);
    }
  };
  feed(1000.0, 10.0, 0, 2000);
  feed(4000.0, 30.0, 2000, 3000);
  EXPECT_NEAR(forget.estimate().stiffness, 4000.0, 1.0);  // old samples weigh 0.99^1000 ~ 4e-5
  EXPECT_LT(keep.estimate().stiffness, 3500.0);           // equal weights mix both materials
}

#ifndef IMPACT_MINI_TEST
int main(int argc, char** argv) {
  ::testing::InitGoogleTest(&argc, argv);
  return RUN_ALL_TESTS();
}
#endif
