// Opens a table through the installed header and prints one lookup at the centre of its grid, and
// whether the table names the robot it was built for (impact/built_for.hpp).
#include <impact/built_for.hpp>
#include <impact/rls.hpp>
#include <impact/table.hpp>

#include <cstdio>
#include <string>
#include <vector>

int main(int argc, char** argv) {
  if (argc != 2) return 2;
  impact::Table t;
  std::string message;
  if (t.open(argv[1], &message) != impact::OpenStatus::Ok) {
    std::fprintf(stderr, "%s\n", message.c_str());
    return 1;
  }
  std::vector<double> x;
  for (const auto& a : t.axes()) x.push_back(a.kind == impact::AxisKind::Discrete ? 0.0 : 0.5 * (a.min + a.max));
  const impact::Result r = t.lookup(x.data());
  impact::RecursiveLeastSquares rls;
  rls.add(0.001, 0.0, 2.0);
  impact::BuiltFor built;
  const impact::BuiltForResult spec = impact::read_built_for(t, &built);
  std::printf("consumer: v_safe %.6f m/s, status %s; built for: %s\n", static_cast<double>(r.value),
              impact::to_string(r.status), spec.ok() ? built.robot.c_str() : impact::to_string(spec.status));
  return r.ok() ? 0 : 1;
}
