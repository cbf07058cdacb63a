#include <gtest/gtest.h>

#include <array>
#include <cstdio>
#include <memory>
#include <string>

namespace {

struct Output {
  std::string text;
  int status = -1;
};

Output run(const std::string& args) {
  const std::string cmd = std::string(TILF_EXE) + " " + args + " 2>&1";
  Output out;
  FILE* pipe = popen(cmd.c_str(), "r");
  if (pipe == nullptr) return out;
  std::array<char, 4096> buf{};
  while (const std::size_t n = fread(buf.data(), 1, buf.size(), pipe))
    out.text.append(buf.data(), n);
  out.status = pclose(pipe);
  return out;
}

TEST(Cli, VersionListsEveryLinkedLibrary) {
  const Output out = run("version");
  EXPECT_EQ(out.status, 0) << out.text;
  for (const char* lib :
       {"tilf ", "embree        3.", "opencv        4.", "openexr       3.", "apriltag      3.",
        "cpp-httplib   0.", "nlohmann-json 3.", "libcamera     "}) {
    EXPECT_NE(out.text.find(lib), std::string::npos) << lib << " missing in\n" << out.text;
  }
}

TEST(Cli, HelpListsSubcommandsAndUnknownOnesFail) {
  const Output help = run("--help");
  EXPECT_EQ(help.status, 0);
  EXPECT_NE(help.text.find("version"), std::string::npos) << help.text;
  const Output bad = run("no-such-command");
  EXPECT_NE(bad.status, 0);
}

}  // namespace
