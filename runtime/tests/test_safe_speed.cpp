// Tests of the run-time material rules (issue 9, items 7 and 8): libfranka's force sign
// (impact/franka_force.hpp), the box minimum of a table (Table::lookup_min), the safe-speed policy
// (impact/safe_speed.hpp: no clamped material, all-material minimum before convergence, 0 outside the
// table), the estimator's interval, and the example controller on the stand-in robot.
#include <impact/franka_force.hpp>
#include <impact/rls.hpp>
#include <impact/safe_speed.hpp>
#include <impact/table.hpp>

#include "../examples/approach_controller.hpp"
#include "../examples/stand_in_robot.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdlib>
#include <random>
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

impact::Table open_vector(const std::string& name) {
  impact::Table t;
  std::string why;
  t.open(vectors_dir() + "/" + name, &why);
  return t;
}

// cont4: x [0.3, 0.7] 9 nodes, y [-0.3, 0.3] 7, z [0.1, 0.5] 5, stiffness [500, 5000] 4 (N/m).
constexpr double kLoK = 500.0, kHiK = 5000.0;
constexpr double kPi = 3.141592653589793;

double node(const impact::Axis& a, std::uint32_t j) {  // independent of the reader's own node formula
  return j + 1 == a.count ? a.max : a.min + (a.max - a.min) * j / (a.count - 1);
}

}  // namespace

// ----------------------------------------------------------------------------- item 8: force sign

TEST(FrankaForce, PressingDownInLibfrankasSignGivesAPositiveContactForce) {
  // libfranka: O_F_ext_hat_K is the wrench the robot exerts on the environment. Pressing straight down with
  // 10 N: the robot pushes the block along -z, so O_F_ext_hat_K[2] = -10 (moments arbitrary).
  const std::array<double, 6> pressing{{0.0, 0.0, -10.0, 0.3, -0.2, 0.0}};
  const std::array<double, 3> down{{0.0, 0.0, -1.0}};
  EXPECT_DOUBLE_EQ(impact::contact_force_along(pressing, down), 10.0);
  // The old example's formula f = -n . F gave -10 N: it never passed the 2 N threshold on a real robot.
  const double old = -(down[0] * pressing[0] + down[1] * pressing[1] + down[2] * pressing[2]);
  EXPECT_LT(old, 2.0);
  // Pulling away (the block holds the tool, e.g. a suction cup): negative.
  EXPECT_DOUBLE_EQ(impact::contact_force_along({{0.0, 0.0, 3.0, 0, 0, 0}}, down), -3.0);
  // A normal tilted 30 degrees in the x-z plane, the robot pushing 5 N along it; a tangential push adds nothing.
  const double s = std::sin(kPi / 6.0), c = std::cos(kPi / 6.0);
  const std::array<double, 3> tilted{{s, 0.0, -c}};
  EXPECT_NEAR(impact::contact_force_along({{5.0 * s, 0.0, -5.0 * c, 0, 0, 0}}, tilted), 5.0, 1e-12);
  EXPECT_NEAR(impact::contact_force_along({{5.0 * s + 4.0 * c, 0.0, -5.0 * c + 4.0 * s, 0, 0, 0}}, tilted), 5.0, 1e-12);
  EXPECT_NEAR(impact::contact_force_along({{5.0 * s, 0.0, -5.0 * c, 0, 0, 0}}, {{2 * s, 0.0, -2 * c}}), 5.0, 1e-12);
  EXPECT_TRUE(std::isnan(impact::contact_force_along(pressing, {{0.0, 0.0, 0.0}})));
  EXPECT_TRUE(std::isnan(impact::contact_force_along(pressing, {{NAN, 0.0, -1.0}})));
}

TEST(FrankaForce, TheStandInRobotWritesLibfrankasSign) {
  impact_example::StandInRobot robot;
  robot.k_true = 2600.0;
  robot.d_true = 0.0;
  robot.p[2] = robot.surface - 0.001;  // 1 mm into the block
  const impact_example::StandInState st = robot.read();
  EXPECT_NEAR(st.O_F_ext_hat_K[2], -2.6, 1e-9);  // the robot pushes down on the block: negative z
  EXPECT_NEAR(impact::contact_force(st, robot.normal), 2.6, 1e-9);
}

// ----------------------------------------------------------------------------- lookup_min

TEST(LookupMin, IsTheMinimumOverTheBoxAtTheNodesAndNeverAboveAnyLookupInIt) {
  const impact::Table t = open_vector("cont4.imptab");
  ASSERT_TRUE(t.is_open());
  const impact::Axis& k_axis = t.axes()[3];
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> ux(0.3, 0.7), uy(-0.3, 0.3), uz(0.1, 0.5), uk(kLoK, kHiK);
  int boxes = 0, tight = 0;
  for (int trial = 0; trial < 300; ++trial) {
    const double x = ux(rng), y = uy(rng), z = uz(rng);
    double k1 = uk(rng), k2 = uk(rng);
    if (k1 > k2) std::swap(k1, k2);
    const double lo[4] = {x, y, z, k1}, hi[4] = {x, y, z, k2};
    const impact::Result r = t.lookup_min(lo, hi);
    // Independent minimum: the box's ends, every node inside it, and 200 random stiffness values.
    std::vector<double> ks = {k1, k2};
    for (std::uint32_t j = 0; j < k_axis.count; ++j)
      if (node(k_axis, j) > k1 && node(k_axis, j) < k2) ks.push_back(node(k_axis, j));
    for (int i = 0; i < 200; ++i) ks.push_back(k1 + (k2 - k1) * (i + 0.5) / 200.0);
    float smallest = 1e30f;
    bool all_ok = true;
    for (double k : ks) {
      const double p[4] = {x, y, z, k};
      const impact::Result s = t.lookup(p);
      all_ok = all_ok && s.ok();
      if (s.ok()) smallest = std::min(smallest, s.value);
      if (s.ok() && r.ok()) {
        EXPECT_LE(r.value, s.value);
      }
    }
    EXPECT_EQ(r.ok(), all_ok);
    if (r.ok()) {
      ++boxes;
      EXPECT_GE(r.value, smallest * (1.0f - 2e-6f));  // tight: the minimum is at one of the nodes or ends
      tight += r.value >= smallest * (1.0f - 2e-6f);
    }
  }
  EXPECT_GT(boxes, 200);
  EXPECT_EQ(tight, boxes);
}

TEST(LookupMin, OverMaterialsIsBelowEveryMaterialAndRefusesBadBoxes) {
  const impact::Table t = open_vector("cont4.imptab");
  const double x[4] = {0.45, 0.1, 0.3, 123456.0};  // the stiffness coordinate is ignored
  const impact::Result all = t.lookup_min_over_materials(x);
  ASSERT_TRUE(all.ok());
  float lowest = 1e30f;
  std::vector<double> ks;
  for (int i = 0; i <= 1000; ++i) ks.push_back(kLoK + (kHiK - kLoK) * i / 1000.0);
  for (std::uint32_t j = 0; j < t.axes()[3].count; ++j) ks.push_back(node(t.axes()[3], j));
  for (double k : ks) {
    const double p[4] = {0.45, 0.1, 0.3, k};
    const impact::Result s = t.lookup(p);
    ASSERT_TRUE(s.ok());
    EXPECT_LE(all.value, s.value);
    lowest = std::min(lowest, s.value);
  }
  EXPECT_GE(all.value, lowest * (1.0f - 2e-6f));
  const double lo[4] = {0.45, 0.1, 0.3, 400.0}, hi[4] = {0.45, 0.1, 0.3, 1000.0};
  EXPECT_EQ(t.lookup_min(lo, hi).status, impact::Status::OutOfRange);  // never clipped into the table
  EXPECT_EQ(t.lookup_min(hi, lo).status, impact::Status::BadQuery);    // lo > hi
  // A box whose cells touch a node that is not ok answers that status (cont4: status[3,2,1,0] unreachable).
  const impact::Axis& ax = t.axes()[0];
  const double bad_lo[4] = {node(ax, 3), node(t.axes()[1], 2), node(t.axes()[2], 1), kLoK};
  const double bad_hi[4] = {node(ax, 3), node(t.axes()[1], 2), node(t.axes()[2], 1), kHiK};
  EXPECT_EQ(t.lookup_min(bad_lo, bad_hi).status, impact::Status::Unreachable);
  // A discrete material axis: the minimum over its labels (mixed: material = dice, sponge, cup).
  const impact::Table m = open_vector("mixed.imptab");
  const double q[4] = {0.2, 0.05, 0.3, 0.0};
  const impact::Result mm = m.lookup_min_over_materials(q);
  float lowest_label = 1e30f;
  bool labels_ok = true;
  for (int label = 0; label < 3; ++label) {
    const double p[4] = {0.2, 0.05, 0.3, static_cast<double>(label)};
    const impact::Result s = m.lookup(p);
    labels_ok = labels_ok && s.ok();
    lowest_label = std::min(lowest_label, s.value);
  }
  EXPECT_EQ(mm.ok(), labels_ok);
  if (mm.ok()) {
    EXPECT_NEAR(mm.value, lowest_label, 2e-6f * lowest_label);
  }
}

// ----------------------------------------------------------------------------- item 7: the speed policy

TEST(SafeSpeed, BeforeConvergenceItIsTheMinimumOverEveryMaterialNotTheCentrePrior) {
  const impact::Table t = open_vector("cont4.imptab");
  const impact::SafeSpeed policy(t);
  const impact::RecursiveLeastSquares empty;
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> ux(0.3, 0.7), uy(-0.3, 0.3), uz(0.1, 0.5);
  int centre_higher = 0;
  for (int i = 0; i < 500; ++i) {
    const double x[4] = {ux(rng), uy(rng), uz(rng), 0.0};
    const impact::SpeedAnswer a = policy.speed(x, empty);
    EXPECT_EQ(a.source, impact::SpeedSource::AllMaterials);
    const impact::Result all = t.lookup_min_over_materials(x);
    EXPECT_EQ(a.result.status, all.status);
    EXPECT_EQ(a.result.value, all.value);
    const double centre[4] = {x[0], x[1], x[2], 0.5 * (kLoK + kHiK)};  // the old example's prior
    const impact::Result c = t.lookup(centre);
    if (c.ok() && a.result.ok()) {
      EXPECT_LE(a.result.value, c.value);
      centre_higher += c.value > a.result.value;
    }
  }
  EXPECT_GT(centre_higher, 100);  // the centre prior promised more than some covered material allows
}

namespace {
impact::RecursiveLeastSquares fitted(double k, double d, double noise_n, int n, unsigned seed) {
  impact::RecursiveLeastSquares rls(1e-12);
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> noise(0.0, noise_n);
  for (int i = 0; i < n; ++i) {
    const double t = i * 1e-3, w = 2.0 * kPi * 2.0;
    const double z = 0.002 * (1.0 - std::cos(w * t)), zd = 0.002 * w * std::sin(w * t);
    rls.add(z, zd, k * z + d * zd + noise(rng));
  }
  return rls;
}
}  // namespace

TEST(SafeSpeed, AConvergedEstimateUsesTheMinimumOverItsIntervalAndOutsideTheTableGivesZero) {
  const impact::Table t = open_vector("cont4.imptab");
  const impact::SafeSpeed policy(t);
  const double x[4] = {0.45, 0.1, 0.3, 0.0};
  const impact::RecursiveLeastSquares inside = fitted(2600.0, 22.0, 0.3, 1000, 1);
  ASSERT_TRUE(policy.converged(inside));
  const impact::MaterialInterval iv = inside.interval95();
  const impact::SpeedAnswer a = policy.speed(x, inside);
  EXPECT_EQ(a.source, impact::SpeedSource::Estimate);
  const double lo[4] = {0.45, 0.1, 0.3, iv.stiffness_lo}, hi[4] = {0.45, 0.1, 0.3, iv.stiffness_hi};
  EXPECT_EQ(a.result.value, t.lookup_min(lo, hi).value);
  for (double k : {iv.stiffness_lo, 0.5 * (iv.stiffness_lo + iv.stiffness_hi), iv.stiffness_hi}) {
    const double p[4] = {0.45, 0.1, 0.3, k};
    EXPECT_LE(a.result.value, t.lookup(p).value);  // the conservative end of the interval, not its centre
  }
  EXPECT_GE(a.result.value, t.lookup_min_over_materials(x).value);  // and no lower than knowing nothing
  // The case: a true stiffness of 1e5 N/m, far above the table's 5000. The old example clamped the
  // estimate to 5000 and used that lookup; now the speed is 0 and says why.
  const impact::RecursiveLeastSquares stiff = fitted(1e5, 22.0, 0.3, 1000, 2);
  ASSERT_TRUE(policy.converged(stiff));
  const impact::SpeedAnswer b = policy.speed(x, stiff);
  EXPECT_EQ(b.source, impact::SpeedSource::OutsideTable);
  EXPECT_EQ(b.result.status, impact::Status::OutOfRange);
  EXPECT_EQ(b.result.value, 0.0f);
  const double clamped[4] = {0.45, 0.1, 0.3, std::clamp(stiff.estimate().stiffness, kLoK, kHiK)};
  EXPECT_GT(t.lookup(clamped).value, 0.05f);  // what the old example would have commanded
  // An interval straddling the table's edge is outside too (k = 4990 +- noise): never clipped.
  const impact::RecursiveLeastSquares edge = fitted(4990.0, 22.0, 3.0, 1000, 3);
  const impact::MaterialInterval ie = edge.interval95();
  if (policy.converged(edge) && ie.stiffness_hi > kHiK) {
    EXPECT_EQ(policy.speed(x, edge).result.value, 0.0f);
  }
}

TEST(SafeSpeed, TheEstimatorIntervalCoversTheTrueValuesAbout95PercentOfTheTime) {
  int covered_k = 0, covered_d = 0;
  const int trials = 300;
  for (int i = 0; i < trials; ++i) {
    const impact::MaterialInterval iv = fitted(2600.0, 22.0, 0.5, 400, 100u + static_cast<unsigned>(i)).interval95();
    ASSERT_TRUE(iv.valid);
    covered_k += iv.stiffness_lo <= 2600.0 && 2600.0 <= iv.stiffness_hi;
    covered_d += iv.damping_lo <= 22.0 && 22.0 <= iv.damping_hi;
  }
  // Binomial(300, 0.95): mean 285, sd 3.8; 270..299 holds with probability > 0.9999.
  EXPECT_GE(covered_k, 270);
  EXPECT_LE(covered_k, 299);
  EXPECT_GE(covered_d, 270);
  EXPECT_LE(covered_d, 299);
}

// ----------------------------------------------------------------------------- the example on the stand-in

namespace {
struct StandInRun {
  int cycles_ok = 0, outside = 0, above_policy = 0, moved_while_not_ok = 0, before_convergence_not_min = 0;
  bool contact = false;
  double top_speed = 0.0;
  int overspeed = 0, first_overspeed = -1;  // cycles flagged, and the first of them
};

// push: the stand-in moves at push_gain * v_cmd + push_offset (1, 0: it tracks the command exactly)
StandInRun run_stand_in(const impact::Table& t, double k_true, double q_offset, int cycles, double push_gain = 1.0,
                        double push_offset = 0.0) {
  impact_example::StandInRobot robot;
  robot.k_true = k_true;
  robot.q_offset = q_offset;
  robot.p = {{0.45, 0.1, 0.36}};
  robot.surface = 0.30;
  impact_example::ApproachConfig config;
  config.check_posture = t.has_posture();
  impact_example::ApproachController<impact_example::StandInState> ctrl(t, config);
  const impact::SafeSpeed policy(t);
  StandInRun r;
  for (int i = 0; i < cycles; ++i) {
    const impact_example::StandInState s = robot.read(&t);
    const impact_example::CycleOutput out = ctrl.cycle(s, 1e-3);
    r.cycles_ok += out.speed.result.ok();
    r.outside += out.speed.source == impact::SpeedSource::OutsideTable;
    if (!out.in_contact) {
      r.above_policy += out.v_cmd > static_cast<double>(out.speed.result.value) + 1e-12;
      r.moved_while_not_ok += !out.speed.result.ok() && out.v_cmd > 0.0 && i == 0;
      r.top_speed = std::max(r.top_speed, out.v_cmd);
    }
    if (!policy.converged(ctrl.estimator())) {
      double x[4] = {s.O_T_EE[12], s.O_T_EE[13], s.O_T_EE[14], 0.0};
      const impact::Result m = config.check_posture ? t.lookup_min_over_materials(x, s.q.data(), s.q.size())
                                                    : t.lookup_min_over_materials(x);
      r.before_convergence_not_min += m.value != out.speed.result.value;
    }
    if (out.overspeed && r.first_overspeed < 0) r.first_overspeed = i;
    r.overspeed += out.overspeed;
    robot.command(out.in_contact ? out.v_cmd : push_gain * out.v_cmd + (out.v_cmd > 0.0 ? push_offset : 0.0), 1e-3);
  }
  r.contact = ctrl.in_contact();
  return r;
}
}  // namespace

TEST(Example, OnTheStandInANonCoveredStiffnessEndsAtZeroAndTheApproachNeverExceedsThePolicy) {
  const impact::Table t = open_vector("cont4.imptab");
  const StandInRun stiff = run_stand_in(t, 1e5, 0.0, 1500);
  EXPECT_TRUE(stiff.contact);              // the force sign is right: contact is detected
  EXPECT_EQ(stiff.above_policy, 0);        // the commanded approach never exceeds the looked-up speed
  EXPECT_EQ(stiff.before_convergence_not_min, 0);  // all-material minimum until converged
  EXPECT_GT(stiff.outside, 500);           // then: the material is not covered, speed 0
  EXPECT_GT(stiff.top_speed, 0.05);        // and the approach did move at the safe speed before contact
  EXPECT_EQ(stiff.overspeed, 0);           // exact tracking never looks faster than the table
  const StandInRun covered = run_stand_in(t, 2600.0, 0.0, 1500);
  EXPECT_TRUE(covered.contact);
  EXPECT_EQ(covered.outside, 0);
  EXPECT_EQ(covered.above_policy, 0);
  EXPECT_EQ(covered.before_convergence_not_min, 0);
}

TEST(Example, AnArmFasterThanTheTableEndsTheApproach) {
  const impact::Table t = open_vector("cont4.imptab");
  const StandInRun exact = run_stand_in(t, 2600.0, 0.0, 300);
  EXPECT_EQ(exact.overspeed, 0);
  EXPECT_GT(exact.top_speed, 0.1);
  // 2 % faster than commanded: inside the tolerance (3 % + 5 mm/s), the approach goes on
  const StandInRun within = run_stand_in(t, 2600.0, 0.0, 300, 1.02);
  EXPECT_EQ(within.overspeed, 0);
  // pushed 10 % faster than commanded (a wrong payload, a drifting model): flagged within the window, then the
  // command falls to 0 at max_fall and stays there
  impact_example::StandInRobot robot;
  robot.p = {{0.45, 0.1, 0.36}};
  impact_example::ApproachConfig config;
  config.check_posture = t.has_posture();
  impact_example::ApproachController<impact_example::StandInState> ctrl(t, config);
  int first = -1;
  double v_at_flag = 0.0, last = 1.0;
  for (int i = 0; i < 400; ++i) {
    const impact_example::CycleOutput out = ctrl.cycle(robot.read(&t), 1e-3);
    if (out.overspeed && first < 0) {
      first = i;
      v_at_flag = out.v_cmd;
    }
    if (first >= 0 && i > first) {
      EXPECT_LE(out.v_cmd, last);  // falling, never rising again
    }
    last = out.v_cmd;
    robot.command(out.in_contact ? out.v_cmd : 1.10 * out.v_cmd, 1e-3);
  }
  EXPECT_GE(first, static_cast<int>(impact_example::kSpeedWindow));
  EXPECT_GT(v_at_flag, 0.02);           // caught while moving, early in the rise
  EXPECT_EQ(last, 0.0);                 // and stopped
  EXPECT_TRUE(ctrl.overspeed());
}

TEST(Example, APostureOutsideTheTablesToleranceStopsTheApproach) {
  const impact::Table t = open_vector("posture.imptab");  // tolerances 0.01-0.03 rad
  ASSERT_TRUE(t.has_posture());
  const StandInRun same = run_stand_in(t, 2600.0, 0.0, 800);
  EXPECT_GT(same.cycles_ok, 700);
  EXPECT_GT(same.top_speed, 0.05);
  const StandInRun other = run_stand_in(t, 2600.0, 0.05, 800);  // every joint 0.05 rad off the table's posture
  EXPECT_EQ(other.cycles_ok, 0);
  EXPECT_EQ(other.top_speed, 0.0);
  EXPECT_FALSE(other.contact);
}

#ifndef IMPACT_MINI_TEST
int main(int argc, char** argv) {
  ::testing::InitGoogleTest(&argc, argv);
  return RUN_ALL_TESTS();
}
#endif
