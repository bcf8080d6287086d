// panda_loop.cpp: the example 1 kHz approach loop on a stand-in robot (no libfranka needed).
//
// The same controller (approach_controller.hpp) runs on a real robot in franka_loop.cpp, inside
// franka::Robot::control. Here StandInRobot (stand_in_robot.hpp) plays the robot: libfranka's field
// names and signs, a Kelvin-Voigt block under the tool. Everything called in the loop is allocation-free
// and noexcept.
//
// Usage: panda_loop TABLE.imptab [cycles] [k_true N/m] [d_true N s/m]
// The table's axes: x, y, z (m) plus material axes (stiffness, damping, max_penetration or a discrete
// material). Posture-checked lookups are used when the table holds node postures (the stand-in stands
// in exactly the table's posture); without them the lookups are unchecked, valid only because the stand-in
// has no other posture (a real robot must refuse such a table: franka_loop.cpp does).
#include "approach_controller.hpp"
#include "stand_in_robot.hpp"

#include <impact/table.hpp>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <string>

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: %s TABLE.imptab [cycles] [k_true N/m] [d_true N s/m]\n", argv[0]);
    return 2;
  }
  impact::Table table;
  std::string message;
  if (table.open(argv[1], &message) != impact::OpenStatus::Ok) {  // once, before the real-time loop
    std::fprintf(stderr, "refusing the table: %s\n", message.c_str());
    return 2;
  }
  if (const std::string why = impact_example::unsupported_axes(table); !why.empty()) {
    std::fprintf(stderr, "refusing the table: %s\n", why.c_str());
    return 2;
  }
  const int cycles = argc > 2 ? std::atoi(argv[2]) : 2000;
  impact_example::StandInRobot robot;
  if (argc > 3) robot.k_true = std::atof(argv[3]);
  if (argc > 4) robot.d_true = std::atof(argv[4]);
  const int ax = table.axis_index("x");
  if (ax >= 0) robot.p[0] = 0.5 * (table.axes()[static_cast<std::size_t>(ax)].min + table.axes()[static_cast<std::size_t>(ax)].max);
  impact_example::ApproachConfig config;
  config.check_posture = table.has_posture();
  impact_example::ApproachController<impact_example::StandInState> ctrl(table, config);
  const double dt = 1e-3;
  double worst_us = 0.0, top_speed = 0.0;
  int not_ok = 0, outside = 0;
  impact_example::CycleOutput last{};
  for (int i = 0; i < cycles; ++i) {
    const impact_example::StandInState s = robot.read(&table);
    const auto t0 = std::chrono::steady_clock::now();
    last = ctrl.cycle(s, dt);
    const auto t1 = std::chrono::steady_clock::now();
    worst_us = std::max(worst_us, std::chrono::duration<double, std::micro>(t1 - t0).count());
    not_ok += !last.speed.result.ok();
    outside += last.speed.source == impact::SpeedSource::OutsideTable;
    if (!last.in_contact) top_speed = std::max(top_speed, last.v_cmd);
    robot.command(last.v_cmd, dt);
  }
  const impact::MaterialEstimate e = ctrl.estimator().estimate();
  const impact::MaterialInterval iv = ctrl.estimator().interval95();
  std::printf("cycles %d, worst cycle %.2f us (budget 1000 us), lookups not ok: %d, outside the table: %d\n", cycles,
              worst_us, not_ok, outside);
  std::printf("approach: top commanded speed %.4f m/s; contact %s; posture checked: %s\n", top_speed,
              ctrl.in_contact() ? "yes" : "no", config.check_posture ? "yes" : "no (table has no postures)");
  std::printf("last safe speed: %.4f m/s (%s, from %s)\n", static_cast<double>(last.speed.result.value),
              impact::to_string(last.speed.result.status), impact::to_string(last.speed.source));
  std::printf("RLS samples %zu, k = %.1f N/m [%.1f, %.1f], d = %.2f N s/m [%.2f, %.2f] (%s)\n", ctrl.estimator().count(),
              e.stiffness, iv.stiffness_lo, iv.stiffness_hi, e.damping, iv.damping_lo, iv.damping_hi,
              e.valid ? "valid" : "not yet");
  std::printf("simulated block: k = %.1f N/m, d = %.2f N s/m (z is measured from the last pose below %.1f N, "
              "contact detected at %.0f N)\n",
              robot.k_true, robot.d_true, config.onset_threshold_n, config.contact_threshold_n);
  return 0;
}
