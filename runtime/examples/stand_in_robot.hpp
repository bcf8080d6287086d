// stand_in_robot.hpp: a stand-in for a Panda/FR3 and libfranka, so that the example loop runs anywhere.
//
// StandInState has the three franka::RobotState fields the example reads, with libfranka's conventions:
// O_T_EE (column-major 4x4, base frame), O_F_ext_hat_K (the wrench the ROBOT EXERTS ON THE ENVIRONMENT,
// base frame: pressing down gives O_F_ext_hat_K[2] < 0) and q (rad). The robot tracks the commanded speed
// along the normal exactly and presses onto a Kelvin-Voigt block, f = max(0, k z + d zd). Its joint
// angles are the table's node posture at the tool position (channels q_node_<i>) plus `q_offset`, so the
// posture check can be exercised; a table without posture data gives q = 0.
#pragma once

#include <impact/table.hpp>

#include <algorithm>
#include <array>
#include <string>

namespace impact_example {

struct StandInState {
  std::array<double, 16> O_T_EE{};
  std::array<double, 6> O_F_ext_hat_K{};
  std::array<double, 7> q{};
};

struct StandInRobot {
  std::array<double, 3> p{{0.5, 0.0, 0.32}};          // tool position, m
  std::array<double, 3> normal{{0.0, 0.0, -1.0}};     // into the material
  double surface = 0.30;                              // the block's surface: p . n = -surface (n = -z)
  double k_true = 2600.0, d_true = 22.0;              // N/m, N s/m
  double speed = 0.0;                                 // along n, m/s
  double q_offset = 0.0;                              // rad, added to every joint of the node posture
  std::array<double, impact::Table::kMaxAxes> table_point{};  // material coordinates for the posture lookup

  double penetration() const { return (normal[0] * p[0] + normal[1] * p[1] + normal[2] * p[2]) - (-surface); }

  StandInState read(const impact::Table* table = nullptr) const {
    StandInState s;
    s.O_T_EE = {1, 0, 0, 0, 0, -1, 0, 0, 0, 0, -1, 0, p[0], p[1], p[2], 1};  // tool pointing down
    const double z = penetration();
    const double f = z > 0.0 ? std::max(0.0, k_true * z + d_true * speed) : 0.0;  // the block on the tool: -f n
    for (int i = 0; i < 3; ++i) s.O_F_ext_hat_K[static_cast<std::size_t>(i)] = f * normal[static_cast<std::size_t>(i)];
    if (table != nullptr) {  // the posture the table was built for, at this tool position
      std::array<double, impact::Table::kMaxAxes> x = table_point;
      for (std::size_t a = 0; a < table->dims(); ++a) {
        const std::string& name = table->axes()[a].name;
        if (name == "x") x[a] = p[0];
        if (name == "y") x[a] = p[1];
        if (name == "z") x[a] = p[2];
      }
      for (std::size_t j = 0; j < 7; ++j) {
        const int c = table->channel_index("q_node_" + std::to_string(j));
        s.q[j] = (c >= 0 ? static_cast<double>(table->lookup(x.data(), c).value) : 0.0) + q_offset;
      }
    }
    return s;
  }

  void command(double v_along_n, double dt) {  // ideal velocity tracking along n
    speed = v_along_n;
    for (int i = 0; i < 3; ++i) p[static_cast<std::size_t>(i)] += normal[static_cast<std::size_t>(i)] * v_along_n * dt;
  }
};

}  // namespace impact_example
