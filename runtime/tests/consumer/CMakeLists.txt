# A downstream project that uses the installed runtime: proves the install/export rules work.
cmake_minimum_required(VERSION 3.16)
project(impact_consumer LANGUAGES CXX)
find_package(impact 0.1 REQUIRED CONFIG)
add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE impact::table)
