// The bad-input corpus (tests/corpus, made by make_corpus.py): each case through the CLI gives
// its exit code and message, writes no file, and leaves earlier outputs untouched.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "test_util.h"

namespace caustica {
namespace {

namespace fs = std::filesystem;
using testing::causticaBinary;
using testing::runCommand;
using testing::TempDir;

const std::string kCorpus = CAUSTICA_SOURCE_DIR "/tests/corpus";

std::string readFile(const std::string& p) {
  std::ifstream in(p, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), {});
}

TEST(Corpus, EveryBadInputGivesItsMessageAndWritesNothing) {
  std::ifstream in(kCorpus + "/cases.json");
  const auto cases = nlohmann::json::parse(in);
  ASSERT_GE(cases.size(), 25u);
  for (const auto& c : cases) {
    TempDir out;
    // An earlier output in the folder must survive a failed run byte for byte.
    const std::string earlier = out.file("object.stl");
    std::ofstream(earlier) << "an earlier run's output";
    const std::string args = c["args"];
    std::string text;
    const int code = runCommand(
        "cd " + kCorpus + " && " + causticaBinary() + " " + args + " -o " + out.path(), &text);
    EXPECT_EQ(code, c["exit"].get<int>()) << args << "\n" << text;
    EXPECT_NE(text.find(c["message"].get<std::string>()), std::string::npos)
        << args << ": expected '" << c["message"].get<std::string>() << "' in:\n"
        << text;
    EXPECT_EQ(readFile(earlier), "an earlier run's output") << args;
    size_t entries = 0;
    for (const auto& e : fs::recursive_directory_iterator(out.path()))
      entries += e.is_regular_file();
    EXPECT_EQ(entries, 1u) << args << ": wrote files on bad input";
  }
}

TEST(Corpus, OneByOneImageIsAValidUniformTarget) {
  TempDir out;
  std::string text;
  EXPECT_EQ(runCommand("cd " + kCorpus + " && " + causticaBinary() +
                           " design scenes/one_by_one_image.json -o " + out.path(),
                       &text),
            0)
      << text;
  EXPECT_TRUE(fs::exists(out.file("object.stl")));
}

}  // namespace
}  // namespace caustica
