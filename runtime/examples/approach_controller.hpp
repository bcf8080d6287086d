// approach_controller.hpp: the 1 kHz logic of the examples, shared by the stand-in robot (panda_loop.cpp,
// run in the tests) and the libfranka callback (franka_loop.cpp, built where libfranka is found).
//
// Each cycle: the contact force along n from the robot's force estimate (impact/franka_force.hpp,
// libfranka's sign), contact detection at a threshold (paper: 2 N), the online Kelvin-Voigt estimate in
// contact (impact/rls.hpp, eqs. 20-22), and the safe approach speed (impact/safe_speed.hpp: never a
// clamped material, the minimum over every covered material until the estimate has converged, 0 for a
// material outside the table, posture-checked with the measured joint angles). Before contact the
// commanded speed along n follows the looked-up speed, with a bounded rise and a fast fall, and the arm's
// measured speed along n (O_T_EE over 10 cycles) is compared with what the table allowed over those cycles:
// faster than that (3 % + 5 mm/s) ends the approach, the command falling to 0 (`overspeed`); after contact
// a gentle probing motion (2 mm, 2 Hz) feeds the estimator. Allocation-free and noexcept after
// construction. `State` is franka::RobotState or any type with its fields O_T_EE, O_F_ext_hat_K and q.
#pragma once

#include <impact/franka_force.hpp>
#include <impact/rls.hpp>
#include <impact/safe_speed.hpp>
#include <impact/table.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <string>

namespace impact_example {

struct ApproachConfig {
  std::array<double, 3> normal{{0.0, 0.0, -1.0}};  // into the material, unit
  double contact_threshold_n = 2.0;                 // N (paper: 2 N)
  // N: the penetration is measured from the last pose whose force was at most this (above the noise of the
  // force estimate), not from the pose at detection: k z0 at the 2 N detection would bias k upwards.
  double onset_threshold_n = 0.5;
  double speed_scale = 1.0;                         // (0, 1]: fraction of the looked-up speed commanded
  double max_rise = 1.0;                            // m/s^2: the commanded speed rises at most this fast
  double max_fall = 10.0;                           // m/s^2: and falls at most this fast (libfranka: 13)
  double probe_amplitude = 0.002;                   // m: penetration of the probing motion after contact
  double probe_frequency = 2.0;                     // Hz
  bool check_posture = true;                        // posture-checked lookups with State::q
  // The arm's measured speed along n (from O_T_EE over the last kSpeedWindow cycles) may exceed the mean
  // speed the table allowed over those cycles by this fraction plus overspeed_floor (m/s, pose noise and
  // libfranka's tracking lag); past it the approach is ended: the command falls to 0 at max_fall.
  double overspeed_tolerance = 0.03;
  double overspeed_floor = 0.005;
};

inline constexpr std::size_t kSpeedWindow = 10;  // cycles over which the measured speed is averaged

struct CycleOutput {
  double v_cmd;               // commanded speed along n, m/s (positive: into the material)
  impact::SpeedAnswer speed;  // the safe speed looked up this cycle
  double force;               // contact force along n, N (positive: pressing in)
  bool in_contact;
  bool overspeed;  // the measured approach was faster than the table allowed: the approach is being ended
};

/// Why a table cannot drive the example, or an empty string: its configuration axes must be x, y, z
/// (m, base frame, the EE frame of O_T_EE) or joint angles named "..joint<i>" (i = 1..7); the other axes
/// must be material axes (impact::Table::is_material_axis).
inline std::string unsupported_axes(const impact::Table& t) {
  for (const impact::Axis& a : t.axes()) {
    if (a.name == "x" || a.name == "y" || a.name == "z" || impact::Table::is_material_axis(a.name)) continue;
    const std::size_t at = a.name.rfind("joint");
    if (at != std::string::npos && a.name.size() == at + 6 && a.name[at + 5] >= '1' && a.name[at + 5] <= '7') continue;
    return "axis " + a.name + " is neither a tool position (x, y, z), a joint angle (..joint1-7) nor a material axis";
  }
  return {};
}

template <typename State>
class ApproachController {
 public:
  /// The table must pass unsupported_axes() (checked by the caller before the loop).
  ApproachController(const impact::Table& table, ApproachConfig config) noexcept
      : table_(table), speed_(table), config_(config) {
    for (std::size_t a = 0; a < table.dims() && a < impact::Table::kMaxAxes; ++a) {
      const std::string& n = table.axes()[a].name;
      source_[a] = n == "x" ? 12 : n == "y" ? 13 : n == "z" ? 14 : -1;  // O_T_EE index
      joint_[a] = -1;
      if (source_[a] < 0 && !impact::Table::is_material_axis(n) && n.size() >= 6) joint_[a] = n.back() - '1';
    }
  }

  /// One cycle of dt seconds.
  CycleOutput cycle(const State& s, double dt) noexcept {
    const double f = impact::contact_force(s, config_.normal);
    const double* p = &s.O_T_EE[12];
    const std::array<double, 3>& n = config_.normal;
    const double along = n[0] * p[0] + n[1] * p[1] + n[2] * p[2];  // tool position along n, m
    if (!in_contact_ && !(f > config_.onset_threshold_n)) free_along_ = along;
    if (!in_contact_ && f > config_.contact_threshold_n) {
      in_contact_ = true;
      z0_ = free_along_;  // penetration measured from the last pose below the onset force
      prev_pen_ = along - z0_;
      contact_time_ = 0.0;
    }
    if (in_contact_) {
      const double pen = along - z0_;
      const double pen_rate = (pen - prev_pen_) / dt;
      prev_pen_ = pen;
      if (f > config_.contact_threshold_n) rls_.add(pen, pen_rate, f);
    }
    double x[impact::Table::kMaxAxes];
    for (std::size_t a = 0; a < table_.dims(); ++a)
      x[a] = source_[a] >= 0 ? s.O_T_EE[static_cast<std::size_t>(source_[a])]
             : joint_[a] >= 0 ? s.q[static_cast<std::size_t>(joint_[a])]
                              : 0.0;  // material axes: not read by SafeSpeed
    const impact::SpeedAnswer answer = config_.check_posture ? speed_.speed(x, rls_, s.q.data(), s.q.size())
                                                             : speed_.speed(x, rls_);
    double v = 0.0;
    if (in_contact_) {  // probing: penetration A (1 - cos(w t)), velocity A w sin(w t)
      const double w = 2.0 * 3.141592653589793 * config_.probe_frequency;
      v = config_.probe_amplitude * w * std::sin(w * contact_time_);
      contact_time_ += dt;
      v_cmd_ = v;
    } else {
      const double allowed = answer.result.ok() ? config_.speed_scale * static_cast<double>(answer.result.value) : 0.0;
      if (measured_faster(along, allowed, dt)) overspeed_ = true;
      const double target = overspeed_ ? 0.0 : allowed;
      v_cmd_ = std::clamp(target, v_cmd_ - config_.max_fall * dt, v_cmd_ + config_.max_rise * dt);
      v_cmd_ = std::max(0.0, v_cmd_);
      v = v_cmd_;
    }
    return {v, answer, f, in_contact_, overspeed_};
  }

  bool overspeed() const noexcept { return overspeed_; }

  const impact::RecursiveLeastSquares& estimator() const noexcept { return rls_; }

 private:
  /// Whether the tool moved along n faster, over the last kSpeedWindow cycles, than the table allowed over
  /// them: the displacement is the sum of each cycle's speed times its dt, each speed at most the cycle's
  /// allowed speed, so the two means compare without a lag between them. Records this cycle.
  bool measured_faster(double along, double allowed, double dt) noexcept {
    const std::size_t i = cycles_ % kSpeedWindow;  // the slot of the cycle kSpeedWindow ago
    bool faster = false;
    if (cycles_ >= kSpeedWindow && window_time_ > 0.0) {
      const double measured = (along - along_[i]) / window_time_;
      const double mean_allowed = allowed_sum_ / window_time_;
      faster = measured > mean_allowed * (1.0 + config_.overspeed_tolerance) + config_.overspeed_floor;
      allowed_sum_ -= allowed_dt_[i];
      window_time_ -= dt_[i];
    }
    along_[i] = along;  // this cycle's pose, and the speed allowed (and dt) from it to the next
    allowed_dt_[i] = allowed * dt;
    dt_[i] = dt;
    allowed_sum_ += allowed_dt_[i];
    window_time_ += dt;
    ++cycles_;
    return faster;
  }

 public:
  bool in_contact() const noexcept { return in_contact_; }

 private:
  const impact::Table& table_;
  impact::SafeSpeed speed_;
  ApproachConfig config_;
  impact::RecursiveLeastSquares rls_{1e-12};
  int source_[impact::Table::kMaxAxes] = {};
  int joint_[impact::Table::kMaxAxes] = {};
  bool in_contact_ = false;
  double z0_ = 0.0, prev_pen_ = 0.0, contact_time_ = 0.0, v_cmd_ = 0.0;
  double free_along_ = -1e300;  // along-n position of the last pose below the onset force
  std::array<double, kSpeedWindow> along_{}, allowed_dt_{}, dt_{};  // the last cycles' poses along n, allowed steps
  double allowed_sum_ = 0.0, window_time_ = 0.0;
  std::size_t cycles_ = 0;
  bool overspeed_ = false;
};

}  // namespace impact_example
