#!/bin/sh
# A Catch test name with a ';' is cut in two by CMake's list separator when
# catch_discover_tests registers it: ctest then runs filters that match no
# test case, and they pass without running anything. Fail on any such name.
found=$(grep -rnE 'TEST_CASE\("[^"]*;' "$1" --include='*.cpp')
if [ -n "$found" ]; then
  echo "test names with ';' (ctest would run neither half):"
  echo "$found"
  exit 1
fi
echo "no test name has a ';'"
