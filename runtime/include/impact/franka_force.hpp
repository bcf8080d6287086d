// impact/franka_force.hpp: the contact force along the normal from libfranka's force estimate.
//
// libfranka's franka::RobotState::O_F_ext_hat_K (std::array<double, 6>: force [N] then moment [N m],
// base frame) is the estimated wrench that the ROBOT EXERTS ON THE ENVIRONMENT (libfranka's sign, see
// docs/log-formats.md). Pressing straight down onto a block therefore gives O_F_ext_hat_K[2] < 0, and
// the block's reaction on the robot is -O_F_ext_hat_K[0..2].
//
// impact's contact normal n points INTO the material (default (0, 0, -1): straight down), and the
// contact force f of the Kelvin-Voigt model f = k z + d zd is positive while the tool presses in:
//
//     f = n . F_robot_on_env = n[0] O_F_ext_hat_K[0] + n[1] O_F_ext_hat_K[1] + n[2] O_F_ext_hat_K[2]
//
// e.g. n = (0, 0, -1), pressing down with 10 N: O_F_ext_hat_K[2] = -10, f = -(-10) = +10 N. A pull
// away from the surface (or sensor bias) gives f < 0. Allocation-free and noexcept (1 kHz loops).
#pragma once

#include <array>
#include <cmath>

#include <impact/detail/fp_contract.hpp>

IMPACT_FP_CONTRACT_OFF_BEGIN
namespace impact {

/// Contact force (N) along the unit normal n (into the material) from libfranka's O_F_ext_hat_K: positive
/// when the robot presses into the material. n is normalised here; a zero or non-finite n gives NaN (a
/// NaN force never passes a contact threshold: check the normal once, before the loop).
inline double contact_force_along(const std::array<double, 6>& O_F_ext_hat_K,
                                  const std::array<double, 3>& n) noexcept {
  const double norm = std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
  if (!(norm > 0.0) || !std::isfinite(norm)) return std::nan("");
  return (n[0] * O_F_ext_hat_K[0] + n[1] * O_F_ext_hat_K[1] + n[2] * O_F_ext_hat_K[2]) / norm;
}

/// The same from a robot state: franka::RobotState, or any type with an O_F_ext_hat_K member of
/// libfranka's type and sign (this header does not include libfranka).
template <typename RobotState>
inline double contact_force(const RobotState& state, const std::array<double, 3>& n) noexcept {
  return contact_force_along(state.O_F_ext_hat_K, n);
}

}  // namespace impact

IMPACT_FP_CONTRACT_OFF_END
