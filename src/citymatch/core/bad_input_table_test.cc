// docs/bad-inputs.md lists every input kind x defect and what citymatch
// does; each row names the tests that check it. This test keeps the table
// honest: every named test must exist among the *_test.cc files (so CI runs
// it), and every row must name one.
#include <gtest/gtest.h>

#include <filesystem>
#include <regex>
#include <set>
#include <string>

#include "citymatch/core/file_util.h"
#include "citymatch/core/test_paths.h"

namespace citymatch {
namespace {

namespace fs = std::filesystem;

// "Suite.Name" of every TEST / TEST_F / TEST_P in the sources.
std::set<std::string> DefinedTests() {
  std::set<std::string> names;
  const std::regex def(R"(\bTEST(?:_F|_P)?\(\s*([A-Za-z0-9_]+)\s*,\s*([A-Za-z0-9_]+)\s*\))");
  for (const auto& e : fs::recursive_directory_iterator(fs::path(TestSourceDir()) / "src")) {
    const std::string p = e.path().string();
    if (!e.is_regular_file() || p.size() < 8 || p.compare(p.size() - 8, 8, "_test.cc") != 0) {
      continue;
    }
    const std::string text = ReadFile(p);
    for (std::sregex_iterator it(text.begin(), text.end(), def), end; it != end; ++it) {
      names.insert((*it)[1].str() + "." + (*it)[2].str());
    }
  }
  return names;
}

TEST(BadInputTable, EveryRowNamesTestsThatExist) {
  const std::string doc = JoinPath(TestSourceDir(), "docs/bad-inputs.md");
  ASSERT_TRUE(FileExists(doc)) << doc;
  const std::set<std::string> defined = DefinedTests();
  ASSERT_GT(defined.size(), 300u);
  const std::regex name("`([A-Za-z0-9_]+\\.[A-Za-z0-9_]+)`");
  int rows = 0;
  for (const std::string& line : SplitLines(ReadFile(doc))) {
    // Table rows: "| input | defect | behaviour | tests |", not the header
    // or its separator.
    if (line.rfind("| ", 0) != 0 || line.find("---") != std::string::npos) continue;
    const size_t last = line.rfind('|', line.size() - 2);
    ASSERT_NE(last, std::string::npos) << line;
    const std::string tests = line.substr(last);
    if (tests == "| tests |") continue;  // a table's header
    ++rows;
    int named = 0;
    for (std::sregex_iterator it(tests.begin(), tests.end(), name), end; it != end; ++it) {
      ++named;
      EXPECT_TRUE(defined.count((*it)[1].str())) << "no test " << (*it)[1] << " for: " << line;
    }
    EXPECT_GT(named, 0) << "row without a test: " << line;
  }
  EXPECT_GE(rows, 40) << "the table should cover every input kind";
}

}  // namespace
}  // namespace citymatch
