// franka_loop.cpp: the example approach controller on a real Franka robot, inside franka::Robot::control.
//
// Built only where CMake finds libfranka's C++ package (find_package(Franka)); the same controller runs
// on a stand-in robot in panda_loop.cpp and in the tests (approach_controller.hpp). Cartesian velocity
// control: every 1 ms the callback reads the robot state, the controller computes the contact force
// along n from O_F_ext_hat_K (libfranka's sign, impact/franka_force.hpp), refines the material estimate
// in contact, and looks up the safe speed posture-checked with state.q (impact/safe_speed.hpp); the
// commanded translational velocity is that speed along n before contact, a 2 mm / 2 Hz probing motion
// after it; then the velocity ramps to 0 and the motion finishes.
//
// Usage: franka_loop HOST TABLE.imptab --move [--speed-scale S] [--max-seconds T] [--ignore-realtime]
// Without --move nothing moves: the state is read once and the start pose is checked (dry run).
// The table must hold node postures (a table built before posture certification is refused), its tool
// point must be the EE frame of O_T_EE (set F_T_EE / the end effector in Desk to the table's tool), and
// the start pose must be inside the table with the table's posture. The table must be built for this robot:
// robot 'fr3', this F_T_EE and payload_mass = m_ee + m_load within 5 g (impact/built_for.hpp; checked from
// the first state read, before anything moves). Keep a hand on the user stop.
#include "approach_controller.hpp"

#include <franka/duration.h>
#include <franka/exception.h>
#include <franka/robot.h>
#include <franka/robot_state.h>

#include <impact/built_for.hpp>
#include <impact/table.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>

namespace {

struct Options {
  std::string host, table;
  bool move = false, ignore_realtime = false;
  double speed_scale = 0.5, max_seconds = 10.0;
};

bool parse(int argc, char** argv, Options* o) {
  if (argc < 3) return false;
  o->host = argv[1];
  o->table = argv[2];
  for (int i = 3; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--move") o->move = true;
    else if (a == "--ignore-realtime") o->ignore_realtime = true;
    else if (a == "--speed-scale" && i + 1 < argc) o->speed_scale = std::atof(argv[++i]);
    else if (a == "--max-seconds" && i + 1 < argc) o->max_seconds = std::atof(argv[++i]);
    else return false;
  }
  return o->speed_scale > 0.0 && o->speed_scale <= 1.0 && o->max_seconds > 0.0 && o->max_seconds <= 60.0;
}

}  // namespace

int main(int argc, char** argv) {
  Options opt;
  if (!parse(argc, argv, &opt)) {
    std::fprintf(stderr,
                 "usage: %s HOST TABLE.imptab [--move] [--speed-scale S in (0, 1], default 0.5] "
                 "[--max-seconds T <= 60, default 10] [--ignore-realtime]\n",
                 argv[0]);
    return 2;
  }
  impact::Table table;
  std::string why;
  if (table.open(opt.table, &why) != impact::OpenStatus::Ok) {
    std::fprintf(stderr, "refusing the table: %s\n", why.c_str());
    return 2;
  }
  if (const std::string bad = impact_example::unsupported_axes(table); !bad.empty()) {
    std::fprintf(stderr, "refusing the table: %s\n", bad.c_str());
    return 2;
  }
  if (!table.has_posture()) {
    std::fprintf(stderr, "refusing the table: it holds no node postures, so a lookup cannot be checked against the "
                         "robot's posture; rebuild it with this version of impact\n");
    return 2;
  }
  impact_example::ApproachConfig config;
  config.speed_scale = opt.speed_scale;
  config.check_posture = true;
  const std::array<double, 3> n = config.normal;
  try {
    franka::Robot robot(opt.host, opt.ignore_realtime ? franka::RealtimeConfig::kIgnore
                                                      : franka::RealtimeConfig::kEnforce);
    const franka::RobotState start = robot.readOnce();
    const impact::BuiltForResult built = impact::check_built_for(
        table, impact::RobotReport{impact::kFr3Robot, start.m_ee, start.m_load, start.F_T_EE});
    if (!built.ok()) {  // another robot's, tool's or payload's table: its speeds do not hold here
      std::fprintf(stderr, "refusing the table: %s\n", built.message.c_str());
      return 2;
    }
    {  // start pose check with a throw-away controller: the table must answer ok here
      impact_example::ApproachController<franka::RobotState> probe(table, config);
      const impact_example::CycleOutput first = probe.cycle(start, 1e-3);
      if (!first.speed.result.ok()) {
        std::fprintf(stderr, "refusing to start: the safe-speed lookup at the start pose is %s (%s); move the robot "
                             "inside the table, in the table's posture\n",
                     impact::to_string(first.speed.result.status), impact::to_string(first.speed.source));
        return 2;
      }
      std::printf("start pose ok: safe speed %.4f m/s (%s); contact force now %.2f N\n",
                  static_cast<double>(first.speed.result.value), impact::to_string(first.speed.source), first.force);
    }
    if (!opt.move) {
      std::printf("dry run: nothing moved (give --move to approach)\n");
      return 0;
    }
    impact_example::ApproachController<franka::RobotState> ctrl(table, config);
    double t = 0.0, contact_at = -1.0, v_prev = 0.0, top = 0.0;
    bool stopping = false;
    impact::Status last_status = impact::Status::Ok;
    robot.control([&](const franka::RobotState& s, franka::Duration period) -> franka::CartesianVelocities {
      const double dt = period.toSec();
      std::array<double, 6> v{{0.0, 0.0, 0.0, 0.0, 0.0, 0.0}};
      if (dt <= 0.0) return franka::CartesianVelocities(v);  // the first call: period 0
      t += dt;
      const impact_example::CycleOutput out = ctrl.cycle(s, dt);
      last_status = out.speed.result.status;
      if (out.in_contact && contact_at < 0.0) contact_at = t;
      const bool probed = contact_at >= 0.0 && t - contact_at >= 2.0 / config.probe_frequency;
      // the arm measured faster than the table allowed: the controller's command falls to 0; finish there
      stopping = stopping || t >= opt.max_seconds || probed || (out.overspeed && out.v_cmd == 0.0);
      double speed = out.v_cmd;
      if (stopping) {  // ramp to rest at the controller's deceleration, then finish
        const double step = config.max_fall * dt;
        speed = std::abs(v_prev) <= step ? 0.0 : v_prev - std::copysign(step, v_prev);
      }
      v_prev = speed;
      if (!out.in_contact) top = std::max(top, speed);
      for (int i = 0; i < 3; ++i) v[static_cast<std::size_t>(i)] = n[static_cast<std::size_t>(i)] * speed;
      const franka::CartesianVelocities command(v);
      if (stopping && speed == 0.0) return franka::MotionFinished(command);
      return command;
    });
    if (ctrl.overspeed()) {
      std::fprintf(stderr, "the approach was ended: the arm moved faster along n than the table allowed (check the "
                           "payload and tool settings, and the table's robot)\n");
    }
    const impact::MaterialEstimate e = ctrl.estimator().estimate();
    std::printf("done after %.3f s: contact %s, top approach speed %.4f m/s, last lookup %s; k = %.1f N/m, "
                "d = %.2f N s/m (%s, %zu samples)\n",
                t, contact_at >= 0.0 ? "yes" : "no", top, impact::to_string(last_status), e.stiffness, e.damping,
                e.valid ? "valid" : "not yet", ctrl.estimator().count());
    if (ctrl.overspeed()) return 2;
  } catch (const franka::Exception& e) {
    std::fprintf(stderr, "libfranka: %s\n", e.what());
    return 1;
  }
  return 0;
}
