// Tests of impact/built_for.hpp: the robot fields of tables built by `impact tables build` for three robots
// (runtime/tests/built_for_vectors.py, via write_vectors.py) equal what Python reads from them, the check
// accepts the robot, tool and mass they were built for and refuses each other one (the mass verdicts are
// the Python robot client's, RobotTable.check_load), and the reader refuses malformed specs by status.
#include <impact/built_for.hpp>

#include <array>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iostream>
#include <limits>
#include <map>
#include <sstream>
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

std::vector<std::vector<std::string>> rows_of(const std::string& path) {
  std::ifstream in(path);
  std::vector<std::vector<std::string>> rows;
  std::string line;
  while (std::getline(in, line)) {
    std::istringstream ss(line);
    std::vector<std::string> row;
    for (std::string w; ss >> w;) row.push_back(w);
    if (!row.empty()) rows.push_back(row);
  }
  return rows;
}

double hex_double(const std::string& s) { return std::strtod(s.c_str(), nullptr); }

bool same_bits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }

// One built table and what Python says about it.
struct Case {
  std::string table;
  std::map<std::string, std::vector<std::string>> fields;  // first word -> the rest (one line each)
  std::vector<std::array<double, 3>> masses;                // m_ee, m_load, Python's verdict (1 accepted)
};

std::array<double, 16> matrix(const std::vector<std::string>& words) {
  std::array<double, 16> T{};
  for (std::size_t i = 0; i < 16 && i < words.size(); ++i) T[i] = hex_double(words[i]);
  return T;
}

std::vector<Case> cases() {
  std::vector<Case> out;
  for (const auto& row : rows_of(vectors_dir() + "/manifest.txt")) {
    if (row[0] != "built_for" || row.size() != 3) continue;
    Case c;
    c.table = vectors_dir() + "/" + row[1];
    for (const auto& line : rows_of(vectors_dir() + "/" + row[2])) {
      if (line[0] == "mass" && line.size() == 4)
        c.masses.push_back({hex_double(line[1]), hex_double(line[2]), std::atof(line[3].c_str())});
      else
        c.fields[line[0]] = std::vector<std::string>(line.begin() + 1, line.end());
    }
    out.push_back(c);
  }
  return out;
}

const Case* find_case(const std::vector<Case>& all, const std::string& name) {
  for (const Case& c : all)
    if (c.table.size() >= name.size() && c.table.compare(c.table.size() - name.size(), name.size(), name) == 0)
      return &c;
  return nullptr;
}

impact::BuiltFor read_or_fail(const std::string& path) {
  impact::Table t;
  std::string why;
  if (t.open(path, &why) != impact::OpenStatus::Ok) ADD_FAILURE() << "cannot open " << path << ": " << why;
  impact::BuiltFor b;
  const impact::BuiltForResult r = impact::read_built_for(t, &b);
  if (!r.ok()) ADD_FAILURE() << path << ": " << impact::to_string(r.status) << ": " << r.message;
  return b;
}

impact::BuiltForStatus check(const impact::BuiltFor& b, std::string_view robot, double m_ee, double m_load,
                             const std::array<double, 16>& F_T_EE) {
  return impact::check_built_for(b, impact::RobotReport{robot, m_ee, m_load, F_T_EE}).status;
}

impact::BuiltForStatus read_text(const std::string& text, impact::BuiltFor* b = nullptr) {
  impact::BuiltFor ignored;
  return impact::read_built_for(text, b ? b : &ignored).status;
}

// A metadata text with a spec whose members are `members` (JSON text, comma-separated).
std::string spec_text(const std::string& members) { return "{\"kind\":\"x\",\"spec\":{" + members + "}}"; }

const std::string kFr3Hand = R"("f_t_ee":null,"payload_mass":0.0,"robot":"fr3","tool_frame":"fr3_ee")";

}  // namespace

TEST(BuiltFor, ThreeBuiltTablesAreThere) { EXPECT_EQ(cases().size(), 3u); }

TEST(BuiltFor, FieldsEqualPythonsSpec) {
  for (const Case& c : cases()) {
    const impact::BuiltFor b = read_or_fail(c.table);
    EXPECT_EQ(b.robot, c.fields.at("robot").at(0));
    EXPECT_EQ(b.tool_frame, c.fields.at("tool_frame").at(0));
    EXPECT_TRUE(same_bits(b.payload_mass, hex_double(c.fields.at("payload_mass").at(0))));
    const std::vector<std::string>& stored = c.fields.at("f_t_ee");
    if (stored.at(0) == "null") {
      EXPECT_FALSE(b.has_f_t_ee);
    } else {
      ASSERT_TRUE(b.has_f_t_ee);
      ASSERT_EQ(stored.size(), 16u);
      const std::array<double, 16> T = matrix(stored);
      for (std::size_t i = 0; i < 16; ++i) EXPECT_TRUE(same_bits(b.f_t_ee[i], T[i]));
    }
    std::array<double, 16> T{};
    const bool known = impact::tool_transform(b, &T);
    EXPECT_EQ(known, c.fields.at("resolved").at(0) != "none");
    if (!known) continue;
    const std::array<double, 16> python = matrix(c.fields.at("resolved"));
    const std::array<double, 16> model = matrix(c.fields.at("model"));
    for (std::size_t i = 0; i < 16; ++i) {
      EXPECT_TRUE(same_bits(T[i], python[i]));  // as the Python robot client resolves it
      EXPECT_NEAR(T[i], model[i], 1e-12);       // and where the build's robot model has its tool
    }
  }
}

TEST(BuiltFor, TheThreeTablesAreTheRobotsTheBriefNames) {
  const std::vector<Case> all = cases();
  ASSERT_TRUE(find_case(all, "built_for_panda.imptab") && find_case(all, "built_for_fr3_hand.imptab") &&
              find_case(all, "built_for_fr3_tool.imptab"));
  const impact::BuiltFor panda = read_or_fail(find_case(all, "built_for_panda.imptab")->table);
  const impact::BuiltFor hand = read_or_fail(find_case(all, "built_for_fr3_hand.imptab")->table);
  const impact::BuiltFor tool = read_or_fail(find_case(all, "built_for_fr3_tool.imptab")->table);
  EXPECT_EQ(panda.robot, "panda");
  EXPECT_EQ(hand.robot, "fr3");
  EXPECT_FALSE(hand.has_f_t_ee);
  EXPECT_EQ(hand.payload_mass, 0.0);
  EXPECT_TRUE(tool.has_f_t_ee);
  EXPECT_EQ(tool.payload_mass, 0.73);
  std::array<double, 16> T{};
  ASSERT_TRUE(impact::tool_transform(hand, &T));
  EXPECT_TRUE(T == impact::kFrankaHandF_T_EE);
}

TEST(BuiltFor, MassVerdictsAreThePythonRobotClients) {
  for (const Case& c : cases()) {
    const impact::BuiltFor b = read_or_fail(c.table);
    std::array<double, 16> T{};
    if (!impact::tool_transform(b, &T)) continue;  // the Panda table: refused before the mass (below)
    EXPECT_GT(c.masses.size(), 20u);
    int accepted = 0, refused = 0;
    for (const auto& m : c.masses) {
      const impact::BuiltForStatus s = check(b, b.robot, m[0], m[1], T);
      const bool python_accepts = m[2] == 1.0;
      EXPECT_EQ(s, python_accepts ? impact::BuiltForStatus::Ok : impact::BuiltForStatus::OtherMass);
      if (s != (python_accepts ? impact::BuiltForStatus::Ok : impact::BuiltForStatus::OtherMass))
        std::cerr << c.table << ": m_ee " << m[0] << " m_load " << m[1] << "\n";
      (python_accepts ? accepted : refused) += 1;
    }
    EXPECT_GT(accepted, 5);
    EXPECT_GT(refused, 5);
  }
}

TEST(BuiltFor, MassTolerancesEitherWay) {
  const impact::BuiltFor tool = read_or_fail(vectors_dir() + "/built_for_fr3_tool.imptab");
  const impact::BuiltFor hand = read_or_fail(vectors_dir() + "/built_for_fr3_hand.imptab");
  std::array<double, 16> Ttool{}, Thand{};
  ASSERT_TRUE(impact::tool_transform(tool, &Ttool) && impact::tool_transform(hand, &Thand));
  using S = impact::BuiltForStatus;
  EXPECT_EQ(check(tool, "fr3", 0.73, 0.0, Ttool), S::Ok);
  EXPECT_EQ(check(tool, "fr3", 0.0, 0.73, Ttool), S::Ok);  // m_load counts as m_ee does
  EXPECT_EQ(check(tool, "fr3", 0.5, 0.23, Ttool), S::Ok);
  EXPECT_EQ(check(tool, "fr3", 0.0, 0.0, Ttool), S::OtherMass);   // 0.73 kg table, bare flange
  EXPECT_EQ(check(hand, "fr3", 0.73, 0.0, Thand), S::OtherMass);  // 0 kg table, 0.73 kg carried
  EXPECT_EQ(check(hand, "fr3", 0.0, 0.0, Thand), S::Ok);
  EXPECT_EQ(check(tool, "fr3", 0.7349, 0.0, Ttool), S::Ok);
  EXPECT_EQ(check(tool, "fr3", 0.7251, 0.0, Ttool), S::Ok);
  EXPECT_EQ(check(tool, "fr3", 0.7351, 0.0, Ttool), S::OtherMass);
  EXPECT_EQ(check(tool, "fr3", 0.7249, 0.0, Ttool), S::OtherMass);
  EXPECT_EQ(check(hand, "fr3", 0.0049, 0.0, Thand), S::Ok);
  EXPECT_EQ(check(hand, "fr3", 0.005, 0.0, Thand), S::Ok);  // |0.005 - 0| is not above the tolerance
  EXPECT_EQ(check(hand, "fr3", 0.0051, 0.0, Thand), S::OtherMass);
  EXPECT_EQ(check(hand, "fr3", -0.0051, 0.0, Thand), S::OtherMass);
  const impact::BuiltForResult r = impact::check_built_for(tool, impact::RobotReport{"fr3", 0.0, 0.0, Ttool});
  EXPECT_TRUE(r.message.find("payload_mass = 0.000") != std::string::npos);
  EXPECT_TRUE(r.message.find("planned for 0.730 kg") != std::string::npos);
}

TEST(BuiltFor, AnotherRobotOrToolIsRefused) {
  const impact::BuiltFor panda = read_or_fail(vectors_dir() + "/built_for_panda.imptab");
  const impact::BuiltFor hand = read_or_fail(vectors_dir() + "/built_for_fr3_hand.imptab");
  const impact::BuiltFor tool = read_or_fail(vectors_dir() + "/built_for_fr3_tool.imptab");
  std::array<double, 16> Ttool{}, Thand{};
  ASSERT_TRUE(impact::tool_transform(tool, &Ttool) && impact::tool_transform(hand, &Thand));
  using S = impact::BuiltForStatus;
  EXPECT_EQ(check(panda, "fr3", 0.0, 0.0, Thand), S::OtherRobot);
  EXPECT_EQ(check(hand, "panda", 0.0, 0.0, Thand), S::OtherRobot);
  EXPECT_EQ(check(hand, "FR3", 0.0, 0.0, Thand), S::OtherRobot);  // names are compared exactly
  EXPECT_EQ(check(panda, "panda", 0.0, 0.0, Thand), S::UnknownTool);  // a frame of the Panda model
  EXPECT_EQ(check(hand, "fr3", 0.0, 0.0, Ttool), S::OtherTool);
  EXPECT_EQ(check(tool, "fr3", 0.73, 0.0, Thand), S::OtherTool);
  std::array<double, 16> identity{};
  identity[0] = identity[5] = identity[10] = identity[15] = 1.0;
  EXPECT_EQ(check(hand, "fr3", 0.0, 0.0, identity), S::OtherTool);  // no end effector set in Desk
  for (std::size_t i : {0u, 4u, 13u, 14u}) {  // rotation and translation elements, 1e-6 either way
    for (double sign : {1.0, -1.0}) {
      std::array<double, 16> T = Ttool;
      T[i] += sign * 0.9e-6;
      EXPECT_EQ(check(tool, "fr3", 0.73, 0.0, T), S::Ok);
      T = Ttool;
      T[i] += sign * 1.1e-6;
      EXPECT_EQ(check(tool, "fr3", 0.73, 0.0, T), S::OtherTool);
    }
  }
  const impact::BuiltForResult r = impact::check_built_for(hand, impact::RobotReport{"fr3", 0.0, 0.0, Ttool});
  EXPECT_TRUE(r.message.find("[0.0000, 0.0000, 0.1034] m, the Franka Hand") != std::string::npos);
  EXPECT_TRUE(r.message.find("[0.0120, -0.0210, 0.1170] m") != std::string::npos);
}

TEST(BuiltFor, ARobotStateThatIsNotANumberIsRefused) {
  const impact::BuiltFor hand = read_or_fail(vectors_dir() + "/built_for_fr3_hand.imptab");
  const double nan = std::numeric_limits<double>::quiet_NaN();
  using S = impact::BuiltForStatus;
  EXPECT_EQ(check(hand, "fr3", nan, 0.0, impact::kFrankaHandF_T_EE), S::BadRobotState);
  EXPECT_EQ(check(hand, "fr3", 0.0, std::numeric_limits<double>::infinity(), impact::kFrankaHandF_T_EE),
            S::BadRobotState);
  std::array<double, 16> T = impact::kFrankaHandF_T_EE;
  T[14] = nan;
  EXPECT_EQ(check(hand, "fr3", 0.0, 0.0, T), S::BadRobotState);
}

TEST(BuiltFor, TheTableOverloadReadsAndChecks) {
  impact::Table t;
  EXPECT_EQ(impact::check_built_for(t, impact::RobotReport{"fr3", 0.0, 0.0, impact::kFrankaHandF_T_EE}).status,
            impact::BuiltForStatus::NotOpen);
  ASSERT_TRUE(t.open(vectors_dir() + "/built_for_fr3_hand.imptab") == impact::OpenStatus::Ok);
  const impact::BuiltForResult ok =
      impact::check_built_for(t, impact::RobotReport{"fr3", 0.002, 0.0, impact::kFrankaHandF_T_EE});
  EXPECT_TRUE(ok.ok());
  EXPECT_TRUE(ok.message.find("the robot carries 0.002 kg") != std::string::npos);
  impact::Table plain;  // written by encode_table with other metadata: no grid spec
  ASSERT_TRUE(plain.open(vectors_dir() + "/cont4.imptab") == impact::OpenStatus::Ok);
  EXPECT_EQ(impact::check_built_for(plain, impact::RobotReport{"fr3", 0.0, 0.0, impact::kFrankaHandF_T_EE}).status,
            impact::BuiltForStatus::NoSpec);
}

TEST(BuiltFor, ReaderIsStrict) {
  using S = impact::BuiltForStatus;
  impact::BuiltFor b;
  EXPECT_EQ(read_text(spec_text(kFr3Hand), &b), S::Ok);
  EXPECT_EQ(read_text(""), S::NoSpec);
  EXPECT_EQ(read_text("{}"), S::NoSpec);
  EXPECT_EQ(read_text(R"({"other":{"spec":{}}})"), S::NoSpec);  // only the top-level spec counts
  EXPECT_EQ(read_text(R"({"spec":[1]})"), S::NoSpec);
  EXPECT_EQ(read_text("{\"spec\":"), S::NotJson);
  EXPECT_EQ(read_text("[1]"), S::NotJson);
  EXPECT_EQ(read_text(std::string("{\"spec\":{}}\0", 12)), S::NotJson);
  EXPECT_EQ(read_text(spec_text(R"("payload_mass":0.0,"robot":"fr3","tool_frame":"fr3_ee")")), S::MissingField);
  EXPECT_EQ(read_text(spec_text(R"("f_t_ee":null,"payload_mass":0.0,"tool_frame":"fr3_ee")")), S::MissingField);
  EXPECT_EQ(read_text(spec_text(kFr3Hand + R"(,"robot":"panda")")), S::DuplicateField);
  EXPECT_EQ(read_text(spec_text(kFr3Hand) + ",\"spec\":{}}"), S::NotJson);
  EXPECT_EQ(read_text("{\"spec\":{" + kFr3Hand + "},\"spec\":{" + kFr3Hand + "}}"), S::DuplicateField);
  EXPECT_EQ(read_text(spec_text(R"("f_t_ee":null,"payload_mass":-0.1,"robot":"fr3","tool_frame":"fr3_ee")")),
            S::BadField);
  EXPECT_EQ(read_text(spec_text(R"("f_t_ee":null,"payload_mass":"0","robot":"fr3","tool_frame":"fr3_ee")")),
            S::BadField);
  EXPECT_EQ(read_text(spec_text(R"("f_t_ee":null,"payload_mass":0,"robot":3,"tool_frame":"fr3_ee")")),
            S::BadField);
  EXPECT_EQ(read_text(spec_text(R"("f_t_ee":false,"payload_mass":0,"robot":"fr3","tool_frame":"fr3_ee")")),
            S::BadField);
  EXPECT_EQ(read_text(spec_text(R"("f_t_ee":null,"payload_mass":0,"robot":"fr3","tool_frame":null)")),
            S::BadField);
  std::string fifteen = "1", sixteen, seventeen;
  for (int i = 1; i < 15; ++i) fifteen += ",0";
  sixteen = fifteen + ",1";
  seventeen = sixteen + ",0";
  const std::string rest = R"(,"payload_mass":0,"robot":"fr3","tool_frame":"fr3_ee")";
  EXPECT_EQ(read_text(spec_text("\"f_t_ee\":[" + sixteen + "]" + rest), &b), S::Ok);
  EXPECT_TRUE(b.has_f_t_ee && b.f_t_ee[0] == 1.0 && b.f_t_ee[15] == 1.0 && b.f_t_ee[14] == 0.0);
  EXPECT_EQ(read_text(spec_text("\"f_t_ee\":[" + fifteen + "]" + rest)), S::BadField);
  EXPECT_EQ(read_text(spec_text("\"f_t_ee\":[" + seventeen + "]" + rest)), S::BadField);
  EXPECT_EQ(read_text(spec_text("\"f_t_ee\":[" + fifteen + ",\"1\"]" + rest)), S::BadField);
  EXPECT_EQ(read_text(spec_text("\"f_t_ee\":[]" + rest)), S::BadField);
}

TEST(BuiltFor, ReaderDecodesAsPythonDoes) {
  using S = impact::BuiltForStatus;
  impact::BuiltFor b;
  // escapes in keys and values, another member nested deep before the spec, a number that underflows
  std::string deep = "0";
  for (int i = 0; i < 62; ++i) deep = "[" + deep + "]";
  const std::string text = "{\"a\":" + deep + ",\"sp\\u0065c\":{\"f_t_ee\":null,\"payload_mass\":1e-400,"
                           "\"rob\\u006ft\":\"fr\\u0033\",\"tool_frame\":\"fr3_\\u00e9\\ud83d\\ude00\\\"\","
                           "\"x\":{\"robot\":\"panda\"}}}";
  EXPECT_EQ(read_text(text, &b), S::Ok);
  EXPECT_EQ(b.robot, "fr3");
  EXPECT_EQ(b.tool_frame, "fr3_\xc3\xa9\xf0\x9f\x98\x80\"");
  EXPECT_TRUE(b.payload_mass == 0.0 && !std::signbit(b.payload_mass));
  EXPECT_EQ(read_text("{\"a\":[" + deep + "]," + spec_text(kFr3Hand).substr(1)), S::Ok);  // 64 levels
  EXPECT_EQ(read_text("{\"a\":[[" + deep + "]]," + spec_text(kFr3Hand).substr(1)), S::NotJson);  // 65
  EXPECT_EQ(read_text(spec_text(R"("f_t_ee":null,"payload_mass":0,"robot":"fr\ud800","tool_frame":"fr3_ee")")),
            S::BadField);  // a lone surrogate: valid JSON, no UTF-8 for it
  EXPECT_EQ(read_text(spec_text(R"("f_t_ee":null,"payload_mass":7.3e-1,"robot":"fr3","tool_frame":"fr3_ee")"), &b),
            S::Ok);
  EXPECT_EQ(b.payload_mass, 0.73);
  // a name with a line break reads as it is, and the message shows it on one line
  EXPECT_EQ(read_text(spec_text(R"("f_t_ee":null,"payload_mass":0,"robot":"fr3\nx","tool_frame":"fr3_ee")"), &b),
            S::Ok);
  EXPECT_EQ(b.robot, "fr3\nx");
  const impact::BuiltForResult r = impact::check_built_for(b, impact::RobotReport{"fr3", 0.0, 0.0, {}});
  EXPECT_EQ(r.status, S::OtherRobot);
  EXPECT_TRUE(r.message.find("robot 'fr3?x'") != std::string::npos);
}

#ifndef IMPACT_MINI_TEST
int main(int argc, char** argv) {
  ::testing::InitGoogleTest(&argc, argv);
  return RUN_ALL_TESTS();
}
#endif
