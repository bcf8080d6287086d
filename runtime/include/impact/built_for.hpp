// impact/built_for.hpp: the robot a table was built for, read from its grid spec, and the check that the
// robot at hand is that robot (docs/table-format.md, "Using it").
//
// A table's speeds hold only for the robot, tool and payload its grid spec names (`impact tables build`
// stores the spec in the metadata under "spec"). `impact robot impact` refuses another robot's table;
// this is the same check for a C++ control loop, called once before control starts:
//
//   impact::RobotReport report{impact::kFr3Robot, state.m_ee, state.m_load, state.F_T_EE};
//   const impact::BuiltForResult r = impact::check_built_for(table, report);
//   if (!r.ok()) { /* refuse to start, print r.message */ }
//
// The four fields read (spec.robot, spec.payload_mass, spec.tool_frame, spec.f_t_ee) must each be
// present exactly once with the expected type; anything else is a status of its own, never a default.
// Nothing throws (an allocation failure is BuiltForStatus::OutOfMemory); nothing recurses.
#pragma once

#include <impact/detail/json_walk.hpp>
#include <impact/detail/text.hpp>
#include <impact/table.hpp>

#include <array>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <string>
#include <string_view>
#include <utility>

namespace impact {

enum class BuiltForStatus : std::uint8_t {
  Ok = 0,
  NotOpen,         // the table is not open
  NotJson,         // the metadata text is not a strict JSON object (only text that Table::open did not check)
  NoSpec,          // the metadata holds no grid spec object: not built by `impact tables build`
  MissingField,    // the spec lacks robot, payload_mass, tool_frame or f_t_ee
  BadField,        // one of them has the wrong type or value
  DuplicateField,  // a key given twice (JSON readers differ on which one wins)
  OutOfMemory,     // a string could not be allocated
  BadRobotState,   // the robot reports a mass or a transform that is not a finite number
  OtherRobot,      // built for another robot model
  UnknownTool,     // the table's tool is a frame of the robot model, not an F_T_EE that can be compared
  OtherTool,       // built for another F_T_EE
  OtherMass,       // built for another mass beyond the flange
};

inline const char* to_string(BuiltForStatus s) noexcept {
  switch (s) {
    case BuiltForStatus::Ok: return "ok";
    case BuiltForStatus::NotOpen: return "not_open";
    case BuiltForStatus::NotJson: return "not_json";
    case BuiltForStatus::NoSpec: return "no_spec";
    case BuiltForStatus::MissingField: return "missing_field";
    case BuiltForStatus::BadField: return "bad_field";
    case BuiltForStatus::DuplicateField: return "duplicate_field";
    case BuiltForStatus::OutOfMemory: return "out_of_memory";
    case BuiltForStatus::BadRobotState: return "bad_robot_state";
    case BuiltForStatus::OtherRobot: return "other_robot";
    case BuiltForStatus::UnknownTool: return "unknown_tool";
    case BuiltForStatus::OtherTool: return "other_tool";
    case BuiltForStatus::OtherMass: return "other_mass";
  }
  return "invalid";
}

inline constexpr double kPayloadTolerance = 0.005;  // kg, either way (impact/franka/tables.py LOAD_TOLERANCE)
inline constexpr double kToolTolerance = 1e-6;      // largest difference of an F_T_EE element
inline constexpr std::string_view kFr3Robot = "fr3";
inline constexpr std::string_view kFr3ToolFrame = "fr3_ee";  // the frame F_T_EE places on the FR3's flange
// The Franka Hand's F_T_EE, libfranka's default with the hand (impact/robot/presets.py FRANKA_HAND_F_T_EE):
// 0.1034 m along the flange's z, -45 deg about z; column-major, the doubles Python's cos/sin(-pi/4) give.
inline constexpr std::array<double, 16> kFrankaHandF_T_EE = {
    0.7071067811865476, -0.7071067811865475, 0.0, 0.0, 0.7071067811865475, 0.7071067811865476, 0.0, 0.0,
    0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.1034, 1.0};

/// What a table's grid spec says about its robot, as stored.
struct BuiltFor {
  std::string robot;          // spec.robot: "panda", "fr3"
  double payload_mass = 0.0;  // spec.payload_mass, kg beyond the flange (at the tool frame)
  std::string tool_frame;     // spec.tool_frame
  bool has_f_t_ee = false;    // spec.f_t_ee is 16 numbers (false: null)
  std::array<double, 16> f_t_ee{};  // column-major 4 x 4 (libfranka's layout), when has_f_t_ee
};

/// What the robot reports: its model name and, from franka::RobotState, m_ee, m_load and F_T_EE.
struct RobotReport {
  std::string_view robot;
  double m_ee = 0.0;    // kg, the end effector set in Desk
  double m_load = 0.0;  // kg, the load given with set_load
  std::array<double, 16> F_T_EE{};
};

struct BuiltForResult {
  BuiltForStatus status = BuiltForStatus::Ok;
  std::string message;  // one sentence (empty only for OutOfMemory)
  bool ok() const noexcept { return status == BuiltForStatus::Ok; }
};

/// The transform the table's tool is at on the flange: spec.f_t_ee, or the Franka Hand's when it is null.
/// Known only for robot 'fr3' with tool_frame 'fr3_ee'; false otherwise (a frame of the robot model).
inline bool tool_transform(const BuiltFor& b, std::array<double, 16>* out) noexcept {
  if (b.robot != kFr3Robot || b.tool_frame != kFr3ToolFrame) return false;
  *out = b.has_f_t_ee ? b.f_t_ee : kFrankaHandF_T_EE;
  return true;
}

namespace detail {

inline std::string format_number(const char* fmt, double v) {
  char buf[64];
  const int n = std::snprintf(buf, sizeof buf, fmt, v);
  return std::string(buf, n > 0 ? static_cast<std::size_t>(n) : 0u);
}

inline std::string format_translation(const std::array<double, 16>& T) {
  return "[" + format_number("%.4f", T[12]) + ", " + format_number("%.4f", T[13]) + ", " +
         format_number("%.4f", T[14]) + "] m";
}

// A name from the table, for a message: control characters shown as '?'.
inline std::string printable(const std::string& name) {
  std::string out = name;
  for (char& c : out)
    if (static_cast<unsigned char>(c) < 0x20u || c == 0x7f) c = '?';
  return out;
}

enum Field : unsigned { kFieldRobot = 1u, kFieldPayload = 2u, kFieldToolFrame = 4u, kFieldFTEE = 8u };

// spec.f_t_ee: null or exactly 16 numbers.
inline bool read_f_t_ee(JsonWalk& w, BuiltFor* out) {
  if (w.peek() == JsonWalk::Kind::Literal) {
    out->has_f_t_ee = false;
    return w.literal("null");
  }
  if (!w.enter('[')) return false;
  bool first = true;
  std::size_t n = 0;
  while (true) {
    const JsonWalk::Step s = w.next_element(&first);
    if (s == JsonWalk::Step::Close) break;
    if (s == JsonWalk::Step::Error || n == 16 || w.peek() != JsonWalk::Kind::Number ||
        !w.number(&out->f_t_ee[n]))
      return false;
    ++n;
  }
  out->has_f_t_ee = true;
  return n == 16;
}

// One member of the spec (the walk is just past its ':'); `seen` collects the fields read.
inline BuiltForResult read_spec_member(JsonWalk& w, const std::string& key, unsigned* seen, BuiltFor* out) {
  const unsigned field = key == "robot" ? kFieldRobot : key == "payload_mass" ? kFieldPayload
                         : key == "tool_frame" ? kFieldToolFrame : key == "f_t_ee" ? kFieldFTEE : 0u;
  if (field == 0u) {
    if (!w.skip()) return {BuiltForStatus::NotJson, "the metadata could not be walked past spec." + key};
    return {};
  }
  if (*seen & field) return {BuiltForStatus::DuplicateField, "the table's grid spec gives " + key + " twice"};
  *seen |= field;
  bool good = false;
  std::string_view raw;
  if (field == kFieldRobot || field == kFieldToolFrame) {
    std::string& dest = field == kFieldRobot ? out->robot : out->tool_frame;
    good = w.peek() == JsonWalk::Kind::String && w.string(&raw) && decode_json_string(raw, &dest);
  } else if (field == kFieldPayload) {
    good = w.peek() == JsonWalk::Kind::Number && w.number(&out->payload_mass) && out->payload_mass >= 0.0;
  } else {
    good = read_f_t_ee(w, out);
  }
  if (!good) {
    const char* want = field == kFieldPayload ? "a mass >= 0 (kg)"
                       : field == kFieldFTEE  ? "null or 16 numbers"
                                              : "a string";
    return {BuiltForStatus::BadField, "the table's grid spec has a " + key + " that is not " + want};
  }
  return {};
}

// Calls on_member(key) for each member of the object at the cursor (its '{' already consumed), with the
// walk just past the member's ':'; stops at the first result that is not ok. `where` names the object.
template <class OnMember>
BuiltForResult for_each_member(JsonWalk& w, const char* where, OnMember&& on_member) {
  bool first = true;
  std::string key;
  while (true) {
    std::string_view raw;
    const JsonWalk::Step s = w.next_member(&first, &raw);
    if (s == JsonWalk::Step::Close) return {};
    key.clear();
    if (s == JsonWalk::Step::Error || !decode_json_string(raw, &key))
      return {BuiltForStatus::NotJson, std::string(where) + " could not be walked"};
    BuiltForResult r = on_member(key);
    if (!r.ok()) return r;
  }
}

inline BuiltForResult read_spec(JsonWalk& w, BuiltFor* out) {
  if (!w.enter('{')) return {BuiltForStatus::NoSpec, "the table's metadata \"spec\" is not an object"};
  unsigned seen = 0;
  BuiltForResult r = for_each_member(w, "the table's grid spec",
                                     [&](const std::string& key) { return read_spec_member(w, key, &seen, out); });
  if (!r.ok()) return r;
  const char* names[] = {"robot", "payload_mass", "tool_frame", "f_t_ee"};
  for (unsigned i = 0; i < 4; ++i)
    if (!(seen & (1u << i)))
      return {BuiltForStatus::MissingField, std::string("the table's grid spec has no ") + names[i] +
                                                " (written by another version of impact?); rebuild the table"};
  return {};
}

inline BuiltForResult read_built_for_text(std::string_view text, BuiltFor* out) {
  if (text.empty()) return {BuiltForStatus::NoSpec, "the table's metadata is empty: it holds no grid spec"};
  const auto* bytes = reinterpret_cast<const std::uint8_t*>(text.data());
  if (const JsonError e = check_metadata(bytes, text.size()); e != JsonError::None)
    return {BuiltForStatus::NotJson, std::string("the table's metadata is ") + to_string(e)};
  JsonWalk w(text);
  if (!w.enter('{')) return {BuiltForStatus::NotJson, "the table's metadata is not a JSON object"};
  bool found = false;
  BuiltFor spec;
  BuiltForResult r = for_each_member(w, "the table's metadata", [&](const std::string& key) -> BuiltForResult {
    if (key != "spec") {
      if (!w.skip()) return {BuiltForStatus::NotJson, "the table's metadata could not be walked past " + key};
      return {};
    }
    if (found) return {BuiltForStatus::DuplicateField, "the table's metadata gives \"spec\" twice"};
    found = true;
    return read_spec(w, &spec);
  });
  if (!r.ok()) return r;
  if (!found)
    return {BuiltForStatus::NoSpec, "the table holds no grid spec (not built by `impact tables build`), so the "
                                    "robot it was built for is unknown"};
  *out = std::move(spec);
  return {};
}

}  // namespace detail

/// Reads the robot fields of a metadata text (any text: it is validated first). *out is set only when ok.
inline BuiltForResult read_built_for(std::string_view metadata_json, BuiltFor* out) noexcept {
  try {
    return detail::read_built_for_text(metadata_json, out);
  } catch (...) {  // std::bad_alloc of a string
    return {BuiltForStatus::OutOfMemory, {}};
  }
}

inline BuiltForResult read_built_for(const Table& table, BuiltFor* out) noexcept {
  if (!table.is_open()) return {BuiltForStatus::NotOpen, "the table is not open"};
  return read_built_for(table.metadata_json(), out);
}

namespace detail {

inline BuiltForResult check_built_for_fields(const BuiltFor& t, const RobotReport& r) {
  bool finite = std::isfinite(r.m_ee) && std::isfinite(r.m_load);
  for (double v : r.F_T_EE) finite = finite && std::isfinite(v);
  if (!finite)
    return {BuiltForStatus::BadRobotState, "the robot reports a tool mass (m_ee " + format_number("%g", r.m_ee) +
                                               ", m_load " + format_number("%g", r.m_load) +
                                               " kg) or an F_T_EE that is not a number; check the end-effector "
                                               "settings in Desk"};
  if (t.robot != r.robot)
    return {BuiltForStatus::OtherRobot, "the table was built for robot '" + printable(t.robot) + "', this robot is '" +
                                            std::string(r.robot) + "': build a table for it ([robot] robot = '" +
                                            std::string(r.robot) + "' and this tool's f_t_ee)"};
  std::array<double, 16> T{};
  if (!tool_transform(t, &T))
    return {BuiltForStatus::UnknownTool, "the table's tool is the frame '" + printable(t.tool_frame) +
                                             "' of its robot model, not an F_T_EE on the flange, so it cannot be "
                                             "compared with the robot's F_T_EE; build the table with [robot] "
                                             "f_t_ee = this tool's F_T_EE"};
  double worst = 0.0;
  for (std::size_t i = 0; i < 16; ++i) worst = std::fmax(worst, std::fabs(T[i] - r.F_T_EE[i]));
  if (worst > kToolTolerance)
    return {BuiltForStatus::OtherTool, "the table was built for another tool (F_T_EE translation " +
                                           format_translation(T) + (t.has_f_t_ee ? "" : ", the Franka Hand") +
                                           "); this robot's F_T_EE translation is " + format_translation(r.F_T_EE) +
                                           " (largest element difference " + format_number("%.3g", worst) +
                                           "): set the end effector in Desk to the table's tool or rebuild "
                                           "the table with [robot] f_t_ee = this tool's F_T_EE"};
  const double carried = r.m_ee + r.m_load;
  if (std::fabs(carried - t.payload_mass) > kPayloadTolerance)
    return {BuiltForStatus::OtherMass,
            "the robot is configured to carry " + format_number("%.3f", carried) +
                " kg beyond its flange (end effector and load, RobotState m_ee + m_load), but the table was "
                "planned for " + format_number("%.3f", t.payload_mass) +
                " kg: its speeds hold the limits only for that mass; rebuild it with [robot] payload_mass = " +
                format_number("%.3f", carried) + " (or fix the end-effector settings in Desk if they are wrong)"};
  return {BuiltForStatus::Ok, "the table was built for this robot ('" + printable(t.robot) + "', F_T_EE translation " +
                                  format_translation(T) + ", " + format_number("%.3f", t.payload_mass) +
                                  " kg beyond the flange; the robot carries " + format_number("%.3f", carried) +
                                  " kg)"};
}

}  // namespace detail

/// Is the robot that reports `robot` the one the table fields `t` were read from? Checked in this order:
/// the robot's numbers are finite, the robot name, the tool (F_T_EE within kToolTolerance per element),
/// the mass beyond the flange (m_ee + m_load within kPayloadTolerance of payload_mass, either way).
inline BuiltForResult check_built_for(const BuiltFor& t, const RobotReport& robot) noexcept {
  try {
    return detail::check_built_for_fields(t, robot);
  } catch (...) {  // std::bad_alloc of the message
    return {BuiltForStatus::OutOfMemory, {}};
  }
}

/// Reads the table's robot fields and checks them against `robot`.
inline BuiltForResult check_built_for(const Table& table, const RobotReport& robot) noexcept {
  BuiltFor t;
  BuiltForResult r = read_built_for(table, &t);
  if (!r.ok()) return r;
  return check_built_for(t, robot);
}

}  // namespace impact
