# A user's own project using gameplan through find_package.
cmake_minimum_required(VERSION 3.20)
project(gameplan_consumer LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 20)
find_package(gameplan 0.1 REQUIRED)
add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE gameplan::gameplan)
