#include "citymatch/core/file_util.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <limits>

#include "citymatch/core/error.h"
#include "citymatch/core/format.h"
#include "citymatch/core/hash.h"
#include "citymatch/core/test_util.h"
#include "citymatch/core/utf8.h"

namespace citymatch {
namespace {

namespace fs = std::filesystem;

std::vector<std::string> FilesIn(const std::string& dir) {
  std::vector<std::string> names;
  for (const auto& e : fs::directory_iterator(dir)) names.push_back(e.path().filename().string());
  std::sort(names.begin(), names.end());
  return names;
}

TEST(WriteFileAtomic, WritesReplacesAndLeavesNoTemporaryFile) {
  ScopedTempDir tmp;
  const std::string p = JoinPath(tmp.path(), "sub/dir/out.txt");
  const std::string bytes("a\0b\r\n\xff", 6);
  WriteFileAtomic(p, bytes);
  EXPECT_EQ(ReadFile(p), bytes);
  WriteFileAtomic(p, "second");
  EXPECT_EQ(ReadFile(p), "second");
  EXPECT_EQ(FilesIn(DirName(p)), std::vector<std::string>{"out.txt"});
}

TEST(WriteFileAtomic, FailureIsAnErrorNamingThePathAndKeepsTheOldFile) {
  ScopedTempDir tmp;
  // A folder where the file should go: the rename fails.
  const std::string dir_target = JoinPath(tmp.path(), "taken");
  CreateDirectories(JoinPath(dir_target, "inner"));
  ExpectErrorContaining([&] { WriteFileAtomic(dir_target, "x"); }, {dir_target});
  EXPECT_TRUE(fs::is_directory(JoinPath(dir_target, "inner")));
  // A parent that is a file: the folder cannot be created.
  const std::string file = tmp.Write("plain.txt", "keep");
  const std::string below = JoinPath(file, "child.txt");
  ExpectErrorContaining([&] { WriteFileAtomic(below, "x"); }, {file});
  EXPECT_EQ(ReadFile(file), "keep");
  std::vector<std::string> expected = {"plain.txt", "taken"};
  EXPECT_EQ(FilesIn(tmp.path()), expected);  // no temporary files left behind
}

TEST(ReadFile, MissingAndFolderAreErrorsNamingThePath) {
  ScopedTempDir tmp;
  const std::string missing = JoinPath(tmp.path(), "nope.txt");
  ExpectErrorContaining([&] { ReadFile(missing); }, {missing, "not found"});
  ExpectErrorContaining([&] { ReadFile(tmp.path()); }, {tmp.path(), "directory"});
  EXPECT_EQ(ReadFile(tmp.Write("empty", "")), "");
}

TEST(SplitLines, DropsCarriageReturnsAndKeepsEmptyLines) {
  EXPECT_EQ(SplitLines("a\r\nb\n\nc"), (std::vector<std::string>{"a", "b", "", "c"}));
  EXPECT_EQ(SplitLines("a\n"), std::vector<std::string>{"a"});
  EXPECT_EQ(SplitLines("a\n\n"), (std::vector<std::string>{"a", ""}));
  EXPECT_TRUE(SplitLines("").empty());
  EXPECT_EQ(SplitLines("\r"), std::vector<std::string>{""});
  // Only one '\r' before the newline is a line ending; one inside stays.
  EXPECT_EQ(SplitLines("x\ry\r\r\n"), std::vector<std::string>{"x\ry\r"});
}

TEST(SplitWhitespace, RunsOfSpacesAndTabs) {
  EXPECT_EQ(SplitWhitespace("  a\t\tb  c \r"), (std::vector<std::string>{"a", "b", "c"}));
  EXPECT_TRUE(SplitWhitespace(" \t ").empty());
  EXPECT_TRUE(SplitWhitespace("").empty());
}

TEST(ParseFiniteDouble, AcceptsDecimalNumbersOnly) {
  double v = 0;
  EXPECT_TRUE(ParseFiniteDouble("5123071.514001904", &v));
  EXPECT_EQ(v, 5123071.514001904);
  EXPECT_TRUE(ParseFiniteDouble("-1.5e-3", &v));
  EXPECT_EQ(v, -1.5e-3);
  EXPECT_TRUE(ParseFiniteDouble("+.5", &v));
  EXPECT_EQ(v, 0.5);
  EXPECT_TRUE(ParseFiniteDouble("0", &v));
  EXPECT_EQ(v, 0.0);
  v = 42;
  for (const char* bad : {"", " ", "1e999", "-1e999", "nan", "NaN", "inf", "-inf", "infinity",
                          "1.5x", "1,5", "0x10", " 1", "1 ", "--1", "e5", "."}) {
    EXPECT_FALSE(ParseFiniteDouble(bad, &v)) << "'" << bad << "'";
  }
  EXPECT_EQ(v, 42.0) << "a rejected token leaves the value alone";
}

TEST(IsValidUtf8, AcceptsUtf8AndRejectsOtherBytes) {
  EXPECT_TRUE(IsValidUtf8(""));
  EXPECT_TRUE(IsValidUtf8("car/cam.jpg"));
  EXPECT_TRUE(IsValidUtf8("caf\xc3\xa9/\xe6\x9d\xb1\xe4\xba\xac/\xf0\x9f\x8f\xa0.png"));
  EXPECT_TRUE(IsValidUtf8("\xf4\x8f\xbf\xbf"));  // U+10FFFF
  for (const char* bad : {"caf\xe9.png",         // Latin-1
                          "\xc3",                // truncated sequence
                          "\x80",                // lone continuation byte
                          "\xc0\xaf",            // overlong '/'
                          "\xe0\x80\xaf",        // overlong '/'
                          "\xed\xa0\x80",        // surrogate U+D800
                          "\xf4\x90\x80\x80",    // above U+10FFFF
                          "\xff"}) {
    EXPECT_FALSE(IsValidUtf8(bad)) << bad;
  }
}

TEST(Paths, JoinDirBaseAbsolute) {
  EXPECT_EQ(JoinPath("a/b", "c.txt"), "a/b/c.txt");
  EXPECT_EQ(JoinPath("", "c.txt"), "c.txt");
  EXPECT_EQ(JoinPath("a", "/abs/c.txt"), "/abs/c.txt");
  EXPECT_EQ(DirName("a/b/c.txt"), "a/b");
  EXPECT_EQ(DirName("c.txt"), "");
  EXPECT_EQ(BaseName("a/b/c.txt"), "c.txt");
  EXPECT_TRUE(IsAbsolutePath("/x"));
  EXPECT_FALSE(IsAbsolutePath("x/y"));
  EXPECT_FALSE(IsAbsolutePath(""));
}

TEST(FileExists, OnlyRegularFiles) {
  ScopedTempDir tmp;
  EXPECT_TRUE(FileExists(tmp.Write("f", "1")));
  EXPECT_FALSE(FileExists(tmp.path()));
  EXPECT_FALSE(FileExists(JoinPath(tmp.path(), "missing")));
}

TEST(FormatLocation, FileLineWhat) {
  EXPECT_EQ(FormatLocation("pairs.txt", 3, "bad"), "pairs.txt:3: bad");
  EXPECT_EQ(FormatLocation("pairs.txt", 0, "bad"), "pairs.txt: bad");
  ExpectErrorContaining([] { ThrowInputError("f.json", 7, "what"); }, {"f.json:7: what"});
}

TEST(FormatRoundTrip, ParsesBackToTheSameDouble) {
  for (double x : {0.1, 1.0 / 3.0, 5123071.514001904, -2.5e-300, 1e300,
                   std::numeric_limits<double>::denorm_min(), 0.0}) {
    EXPECT_EQ(std::strtod(FormatRoundTrip(x).c_str(), nullptr), x) << FormatRoundTrip(x);
  }
  EXPECT_EQ(FormatRoundTrip(0.1), "0.10000000000000001");
}

TEST(FormatShort, SignificantDigitsWhateverTheSize) {
  EXPECT_EQ(FormatShort(1e300), "1e+300");
  EXPECT_EQ(FormatShort(-3.14159265), "-3.14159");
  EXPECT_EQ(FormatShort(1234.5678, 3), "1.23e+03");
  EXPECT_EQ(FormatShort(0.0), "0");
}

TEST(HashHex, Fnv1a64KnownValues) {
  // Published FNV-1a 64-bit test vectors.
  EXPECT_EQ(HashHex(""), "cbf29ce484222325");
  EXPECT_EQ(HashHex("a"), "af63dc4c8601ec8c");
  EXPECT_EQ(HashHex("foobar"), "85944171f73967e8");
  EXPECT_NE(HashHex(std::string("a\0", 2)), HashHex("a"));
}

}  // namespace
}  // namespace citymatch
