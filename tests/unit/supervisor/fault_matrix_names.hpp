#pragma once
// How gtest names the fault matrices' rows: by their ids, for both stations' tests.
#include <gtest/gtest.h>

#include <ostream>
#include <string>

#include "supervisor/fault_matrix.hpp"

namespace picker {

// A failing row printed by its id, not by the struct's bytes (its padding is uninitialised).
inline void PrintTo(const FaultCase& f, std::ostream* os) { *os << f.id; }

namespace test {

// "camera.drop" -> "camera_drop": a test name.
inline std::string rowName(const ::testing::TestParamInfo<FaultCase>& i) {
  std::string n = i.param.id;
  for (char& ch : n)
    if (ch == '.') ch = '_';
  return n;
}

}  // namespace test
}  // namespace picker
