// panda_loop.cpp: sketch of a 1 kHz Panda control loop that uses an impact table.
//
// It has no libfranka dependency: `RobotState` mirrors the two fields of
// franka::RobotState it needs (O_T_EE, column-major 4x4 of the end effector in
// the base frame; O_F_ext_hat_K, the estimated external wrench in the base
// frame). A simulated robot moves the tool down onto a soft block so that the
// loop can be run anywhere. In a real controller, the body of `cycle()` goes
// into the callback given to franka::Robot::control(); everything it calls is
// allocation-free and noexcept.
//
// Usage: panda_loop TABLE.imptab [cycles]
// The table's axes must be x, y, z (m) plus, for online refinement, continuous
// stiffness and damping axes (named "stiffness", "damping"); other axes (e.g. a
// discrete material) are held at their first node.
#include <impact/rls.hpp>
#include <impact/table.hpp>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

namespace {

struct RobotState {  // the subset of franka::RobotState used here
  std::array<double, 16> O_T_EE{};
  std::array<double, 6> O_F_ext_hat_K{};
};

// A stand-in for the robot: tool point moving down at a commanded speed onto a Kelvin-Voigt block.
struct SimulatedPanda {
  double x = 0.5, y = 0.0, z = 0.32, zd = 0.0;
  double surface = 0.30, k_true = 2600.0, d_true = 22.0;
  RobotState read() const {
    RobotState s;
    s.O_T_EE = {1, 0, 0, 0, 0, -1, 0, 0, 0, 0, -1, 0, x, y, z, 1};  // tool pointing down
    const double pen = surface - z;
    const double f = pen > 0.0 ? std::max(0.0, k_true * pen + d_true * (-zd)) : 0.0;
    s.O_F_ext_hat_K[2] = f;  // the block pushes up (along -n, n = (0, 0, -1))
    return s;
  }
  void command(double v_down, double dt) {  // ideal velocity tracking
    zd = -v_down;
    z += zd * dt;
  }
};

struct Controller {
  const impact::Table& table;
  impact::RecursiveLeastSquares rls{1e-12};
  std::array<double, 3> normal{{0.0, 0.0, -1.0}};  // into the material
  double contact_threshold_n = 2.0;                 // paper: 2 N
  bool in_contact = false;
  double z0 = 0.0, prev_pen = 0.0;
  double k_hat, d_hat;  // start from the table's prior (centre of its ranges)
  int ax_k, ax_d;
  std::vector<double> others;  // coordinates after x, y, z, in table order (sized once, before the loop)
  std::vector<int> other_axes;

  explicit Controller(const impact::Table& t) : table(t) {
    ax_k = t.axis_index("stiffness");
    ax_d = t.axis_index("damping");
    for (std::size_t a = 0; a < t.dims(); ++a) {
      const auto& name = t.axes()[a].name;
      if (name != "x" && name != "y" && name != "z") other_axes.push_back(static_cast<int>(a));
    }
    others.assign(other_axes.size(), 0.0);
    k_hat = ax_k >= 0 ? 0.5 * (t.axes()[ax_k].min + t.axes()[ax_k].max) : 0.0;
    d_hat = ax_d >= 0 ? 0.5 * (t.axes()[ax_d].min + t.axes()[ax_d].max) : 0.0;
    for (std::size_t i = 0; i < other_axes.size(); ++i) others[i] = t.axes()[other_axes[i]].min;
  }

  // One 1 ms cycle: update the material model (eqs. 20-22), look up the safe approach speed.
  impact::Result cycle(const RobotState& s, double dt) noexcept {
    const double* p = &s.O_T_EE[12];
    const double f = -(normal[0] * s.O_F_ext_hat_K[0] + normal[1] * s.O_F_ext_hat_K[1] +
                       normal[2] * s.O_F_ext_hat_K[2]);  // magnitude of the force pushing back
    const double along = normal[0] * p[0] + normal[1] * p[1] + normal[2] * p[2];
    if (!in_contact && f > contact_threshold_n) {
      in_contact = true;
      z0 = along;  // penetration measured from the pose at contact onset
      prev_pen = 0.0;
    }
    if (in_contact) {
      const double pen = along - z0;
      const double pen_rate = (pen - prev_pen) / dt;
      prev_pen = pen;
      if (f > contact_threshold_n) rls.add(pen, pen_rate, f);
      const impact::MaterialEstimate e = rls.estimate();
      if (e.valid && rls.count() > 20) {
        k_hat = e.stiffness;
        d_hat = e.damping;
      }
    }
    for (std::size_t i = 0; i < other_axes.size(); ++i) {
      const int a = other_axes[i];
      if (a == ax_k) others[i] = std::clamp(k_hat, table.axes()[a].min, table.axes()[a].max);
      if (a == ax_d) others[i] = std::clamp(d_hat, table.axes()[a].min, table.axes()[a].max);
    }
    return table.lookup_pose(s.O_T_EE, others.data(), others.size());
  }
};

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: %s TABLE.imptab [cycles]\n", argv[0]);
    return 2;
  }
  impact::Table table;
  std::string message;
  if (table.open(argv[1], &message) != impact::OpenStatus::Ok) {  // once, before the real-time loop
    std::fprintf(stderr, "refusing the table: %s\n", message.c_str());
    return 2;
  }
  const int cycles = argc > 2 ? std::atoi(argv[2]) : 2000;
  SimulatedPanda robot;
  robot.x = 0.5 * (table.axes()[0].min + table.axes()[0].max);
  Controller ctrl(table);
  const double dt = 1e-3;
  double worst_us = 0.0;
  int not_ok = 0;
  int contact_cycle = 0;
  impact::Result last{0.0f, impact::Status::NotOpen};
  for (int i = 0; i < cycles; ++i) {
    const RobotState s = robot.read();
    const auto t0 = std::chrono::steady_clock::now();
    last = ctrl.cycle(s, dt);
    const auto t1 = std::chrono::steady_clock::now();
    worst_us = std::max(worst_us, std::chrono::duration<double, std::micro>(t1 - t0).count());
    not_ok += !last.ok();
    // Before contact: approach at the looked-up safe speed (capped for this demo). After contact:
    // a gentle probing motion, penetration 2 mm (1 - cos(2 pi 2 Hz t)), that feeds the estimator.
    double v = last.ok() ? std::min<double>(last.value, 0.05) : 0.0;
    if (ctrl.in_contact) {
      const double w = 2.0 * 3.141592653589793 * 2.0;
      v = 0.002 * w * std::sin(w * (i - contact_cycle) * dt);
    } else {
      contact_cycle = i + 1;
    }
    robot.command(v, dt);
  }
  const auto e = ctrl.rls.estimate();
  std::printf("cycles %d, worst cycle %.2f us (budget 1000 us), lookups not ok: %d\n", cycles, worst_us, not_ok);
  std::printf("last lookup: %.4f m/s (%s); contact %s; RLS samples %zu, k = %.1f N/m, d = %.2f N s/m (%s)\n",
              last.value, impact::to_string(last.status), ctrl.in_contact ? "yes" : "no", ctrl.rls.count(),
              e.stiffness, e.damping, e.valid ? "valid" : "not yet");
  std::printf("simulated block: k = %.1f N/m, d = %.2f N s/m (z is measured from the %.0f N contact detection, "
              "so the force already present then biases k upwards)\n",
              robot.k_true, robot.d_true, ctrl.contact_threshold_n);
  return 0;
}
