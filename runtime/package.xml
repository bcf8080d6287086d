<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>impact_runtime</name>
  <version>0.1.0</version>
  <description>Header-only C++17 reader of impact safe-velocity tables (posture-checked lookups, the
    all-material minimum, libfranka's force sign) and the online Kelvin-Voigt estimator, for a 1 kHz
    control loop. Consumers: find_package(impact) and link impact::table, or pkg-config impact.</description>
  <maintainer email="maintainers@example.org">impact maintainers</maintainer>
  <license>BSD-3-Clause</license>

  <buildtool_depend>cmake</buildtool_depend>
  <test_depend>gtest</test_depend>

  <export>
    <build_type>cmake</build_type>
  </export>
</package>
