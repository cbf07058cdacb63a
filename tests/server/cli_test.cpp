#include <gtest/gtest.h>
#include <tilf/render/image_io.hpp>

#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <sstream>
#include <string>

namespace {

struct Output {
  std::string text;
  int status = -1;
};

// The command's stdout (args may redirect its stderr).
Output run_stdout_only(const std::string& args) {
  // Appended, not operator+: GCC 12 warns falsely about that chain's memcpy (-Warray-bounds).
  std::string cmd = TILF_EXE;
  cmd.append(" ").append(args);
  Output out;
  FILE* pipe = popen(cmd.c_str(), "r");
  if (pipe == nullptr) return out;
  std::array<char, 4096> buf{};
  while (const std::size_t n = fread(buf.data(), 1, buf.size(), pipe))
    out.text.append(buf.data(), n);
  out.status = pclose(pipe);
  return out;
}

// stdout and stderr together.
Output run(const std::string& args) {
  return run_stdout_only(args + " 2>&1");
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

const std::string kScene = std::string(TILF_SOURCE_DIR) + "/deploy/scenes/studio/scene.json";

std::string temp_dir(const std::string& name) {
  const std::string dir = testing::TempDir() + "/" + name;
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir;
}

TEST(Cli, SceneCheckSummarisesAndBadScenesNameTheField) {
  const Output ok = run("scene check " + kScene);
  EXPECT_EQ(ok.status, 0) << ok.text;
  EXPECT_NE(ok.text.find("panel1"), std::string::npos) << ok.text;
  const std::string dir = temp_dir("bad-scene");
  // The bundled simple-room with its spot's emitter shrunk to nothing.
  std::ifstream in(std::string(TILF_SOURCE_DIR) + "/deploy/scenes/simple-room/scene.json");
  std::string text((std::istreambuf_iterator<char>(in)), {});
  const auto at = text.find("\"radius\": 0.1");
  ASSERT_NE(at, std::string::npos);
  text.replace(at, std::string("\"radius\": 0.1").size(), "\"radius\": 0.0");
  std::ofstream(dir + "/bad.json") << text;
  const Output bad = run("scene check " + dir + "/bad.json");
  EXPECT_NE(bad.status, 0);
  EXPECT_NE(bad.text.find("lights[0].radius"), std::string::npos) << bad.text;
}

TEST(Cli, CaptureBuildInfoSliceAndCompareEndToEnd) {
  const std::string dir = temp_dir("pipeline");
  const Output cap = run("capture synth --scene " + kScene +
                         " --grid 3x2x2 --res 32x16 --spp 4 --out " + dir + "/probes");
  ASSERT_EQ(cap.status, 0) << cap.text;
  ASSERT_TRUE(std::filesystem::exists(dir + "/probes/probe_0011.exr"));
  const Output build = run("ilf build --probes " + dir + "/probes/probes.json --scene " + kScene +
                           " --out " + dir + "/a.tilf");
  ASSERT_EQ(build.status, 0) << build.text;
  const Output info = run("ilf info " + dir + "/a.tilf");
  EXPECT_EQ(info.status, 0) << info.text;
  EXPECT_NE(info.text.find("\"format\":\"tilf-ilf\""), std::string::npos) << info.text;
  EXPECT_NE(info.text.find("\"representation\":\"atlas\""), std::string::npos) << info.text;
  EXPECT_NE(info.text.find("atlas_radiance"), std::string::npos);
  // The table stays selectable.
  const Output table =
      run("ilf build --probes " + dir + "/probes/probes.json --scene " + kScene +
          " --representation table --face-res 8 --dir-res 4 --out " + dir + "/t.tilf");
  ASSERT_EQ(table.status, 0) << table.text;
  const Output table_info = run("ilf info " + dir + "/t.tilf");
  EXPECT_NE(table_info.text.find("hitmap"), std::string::npos) << table_info.text;
  EXPECT_NE(run("ilf build --probes " + dir + "/probes/probes.json --scene " + kScene +
                " --representation hologram --out " + dir + "/h.tilf")
                .status,
            0);
  const Output slice =
      run("ilf slice " + dir + "/a.tilf --at 0,1.0,0 --res 32x16 --out " + dir + "/s.exr");
  EXPECT_EQ(slice.status, 0) << slice.text;
  EXPECT_TRUE(std::filesystem::exists(dir + "/s.exr"));
  const Output face =
      run("ilf slice " + dir + "/a.tilf --face +y --dir 30,45 --out " + dir + "/f.png");
  EXPECT_EQ(face.status, 0) << face.text;
  const Output outside = run("ilf slice " + dir + "/a.tilf --at 0,5,0 --out " + dir + "/o.png");
  EXPECT_NE(outside.status, 0);
  const Output same = run("ilf compare " + dir + "/a.tilf " + dir + "/a.tilf --indirect-only");
  ASSERT_EQ(same.status, 0) << same.text;
  EXPECT_NE(same.text.find("\"mape_percent\": 0.0"), std::string::npos) << same.text;
}

const std::string kStudioDir = std::string(TILF_SOURCE_DIR) + "/deploy/scenes/studio";

TEST(Cli, TrackPrintsChangesAndStatsAsJsonLines) {
  const std::string clip = std::string(TILF_SOURCE_DIR) + "/tests/data/studio_short.mkv";
  const Output out =
      run("track --source \"replay://" + clip + "?pace=asap\" --config " + kStudioDir +
          "/tracking.json --scene " + kStudioDir + "/scene.json --stats-every 0");
  ASSERT_EQ(out.status, 0) << out.text;
  EXPECT_NE(out.text.find("\"type\":\"change\""), std::string::npos) << out.text;
  EXPECT_NE(out.text.find("\"light\":\"panel2\""), std::string::npos) << out.text;
  EXPECT_NE(out.text.find("\"final\":true"), std::string::npos) << out.text;
  EXPECT_NE(out.text.find("\"frames\":45"), std::string::npos) << out.text;
}

TEST(Cli, TrackAndFootageNameTheBadConfigField) {
  const std::string dir = temp_dir("bad-tracking");
  std::ifstream in(kStudioDir + "/tracking.json");
  std::string text((std::istreambuf_iterator<char>(in)), {});
  const auto at = text.find("\"fy\": 623.538291");
  ASSERT_NE(at, std::string::npos);
  text.replace(at, std::string("\"fy\": 623.538291").size(), "\"fy\": -1");
  std::ofstream(dir + "/bad.json") << text;
  const std::string clip = std::string(TILF_SOURCE_DIR) + "/tests/data/studio_short.mkv";
  const Output track =
      run("track --source \"replay://" + clip + "?pace=asap\" --config " + dir + "/bad.json");
  EXPECT_NE(track.status, 0);
  EXPECT_NE(track.text.find("camera.fy"), std::string::npos) << track.text;
  const Output footage =
      run("footage synth --scene " + kStudioDir + "/scene.json --trajectory " + kStudioDir +
          "/trajectory.json --config " + dir + "/bad.json --out " + dir + "/clip.mkv");
  EXPECT_NE(footage.status, 0);
  EXPECT_NE(footage.text.find("camera.fy"), std::string::npos) << footage.text;
}

TEST(Cli, FootageSynthWritesClipAndSidecars) {
  const std::string dir = temp_dir("footage");
  const Output out = run("footage synth --scene " + kStudioDir + "/scene.json --trajectory " +
                         std::string(TILF_SOURCE_DIR) + "/tests/data/studio_short.trajectory.json" +
                         " --config " + kStudioDir + "/tracking.json --res 160x90 --spp 1" +
                         " --max-depth 1 --static-background --out " + dir + "/clip.mkv");
  ASSERT_EQ(out.status, 0) << out.text;
  for (const char* f : {"/clip.mkv", "/clip.json", "/clip.truth.json"})
    EXPECT_TRUE(std::filesystem::exists(dir + f)) << f;
}

TEST(Cli, RenderIlfLightsTheObjectsAtTheCapturedAndAChangedState) {
  const std::string dir = temp_dir("render-ilf");
  ASSERT_EQ(run("capture synth --scene " + kScene + " --grid 2x2x2 --res 32x16 --spp 4 --out " +
                dir + "/probes")
                .status,
            0);
  const Output build = run("ilf build --probes " + dir + "/probes/probes.json --scene " + kScene +
                           " --face-res 8 --dir-res 8 --out " + dir + "/a.tilf");
  ASSERT_EQ(build.status, 0) << build.text;
  const std::string objects = kStudioDir + "/objects.json";
  const std::string size = " --ilf " + dir + "/a.tilf --width 32 --height 18 --spp 2 --passes 2";
  const std::string common = size + " --objects " + objects;
  const Output lit = run("render ilf" + common + " --camera closeup --out " + dir + "/lit.exr");
  ASSERT_EQ(lit.status, 0) << lit.text;
  EXPECT_TRUE(std::filesystem::exists(dir + "/lit.exr"));
  // Compositing layers over a plate of the frame's size (here the frame itself): where no object
  // covers the pixel and the matte is 1, the composite is the plate.
  const Output layers = run("render ilf" + common + " --camera closeup --layers --plate " + dir +
                            "/lit.exr --out " + dir + "/layers.exr");
  ASSERT_EQ(layers.status, 0) << layers.text;
  std::map<std::string, std::vector<float>> ch;
  for (tilf::ExrChannel& c : tilf::read_exr_channels(dir + "/layers.exr"))
    ch[c.name] = std::move(c.values);
  ASSERT_TRUE(ch.contains("A") && ch.contains("matte.G") && ch.contains("composite.G"));
  const tilf::Image plate = tilf::read_exr(dir + "/lit.exr");
  int background = 0;
  for (std::size_t i = 0; i < plate.size(); ++i) {
    if (ch["A"][i] != 0.0f || ch["matte.G"][i] != 1.0f) continue;
    ++background;
    EXPECT_EQ(ch["composite.G"][i], plate.pixels[i].g);
  }
  EXPECT_GT(background, 100);
  const Output png_layers =
      run("render ilf" + common + " --camera closeup --layers --out " + dir + "/layers.png");
  EXPECT_NE(png_layers.text.find("--layers"), std::string::npos) << png_layers.text;
  const Output small_plate =
      run("render ilf --ilf " + dir + "/a.tilf --width 16 --height 18 --objects " + objects +
          " --camera closeup --plate " + dir + "/lit.exr --out " + dir + "/c.png");
  EXPECT_NE(small_plate.text.find("--plate"), std::string::npos) << small_plate.text;
  // The light models are what SLF fitted to these few probes: the panels (the spot is too small).
  std::ofstream(dir + "/moved.json")
      << R"({"lights": [{"id": "panel1", "position": [-1.5, 2.9, 0.5], "color": [1, 0.6, 0.3]}]})";
  std::ofstream(dir + "/camera.json")
      << R"({"type": "perspective", "position": [0, 1.5, 2], "look_at": [0, 0.9, 0]})";
  const Output moved = run("render ilf" + common + " --state " + dir + "/moved.json --camera " +
                           dir + "/camera.json --catcher simulated --out " + dir + "/moved.png");
  ASSERT_EQ(moved.status, 0) << moved.text;
  EXPECT_TRUE(std::filesystem::exists(dir + "/moved.png"));
  const Output ref =
      run("render ref --scene " + kScene + " --objects " + objects +
          " --camera closeup --width 32 --height 18 --spp 2 --out " + dir + "/ref.png");
  EXPECT_EQ(ref.status, 0) << ref.text;

  // Bad input names the field (or the option) and fails.
  std::ofstream(dir + "/bad.json")
      << R"({"materials": {"m": {"type": "mirror"}}, "objects": [{"name": "ball", "material": "m",)"
      << R"( "sphere": {"center": [0, 3, 0], "radius": 0.1}}]})";
  const Output outside =
      run("render ilf" + size + " --objects " + dir + "/bad.json --out " + dir + "/x.png");
  EXPECT_NE(outside.status, 0);
  EXPECT_NE(outside.text.find("objects[0]"), std::string::npos) << outside.text;
  EXPECT_NE(outside.text.find("'ball'"), std::string::npos) << outside.text;
  const Output no_camera = run("render ilf" + common + " --camera nowhere --out " + dir + "/x.png");
  EXPECT_NE(no_camera.status, 0);
  EXPECT_NE(no_camera.text.find("--camera"), std::string::npos) << no_camera.text;
}

// stdout and stderr apart: what a script reads and what a person reads.
struct SplitOutput {
  std::string out, err;
  int status = -1;
};

SplitOutput run_split(const std::string& args, const std::string& dir) {
  const std::string err_file = dir + "/stderr.txt";
  const Output o = run_stdout_only(args + " 2>" + err_file);
  std::ifstream in(err_file);
  return {o.text, std::string((std::istreambuf_iterator<char>(in)), {}), o.status};
}

// stdout carries data only (JSON lines, reports); errors and logs go to stderr.
TEST(Cli, ErrorsAndLogsGoToStderrDataToStdout) {
  const std::string dir = temp_dir("stderr");
  const SplitOutput bad =
      run_split("track --source v4l2:///dev/video9 --config " + kStudioDir + "/tracking.json", dir);
  EXPECT_NE(bad.status, 0);
  EXPECT_EQ(bad.out, "");
  EXPECT_NE(bad.err.find("/dev/video9"), std::string::npos) << bad.err;
  // A command that logs while it works: the log on stderr, its JSON report alone on stdout.
  const std::string clip = std::string(TILF_SOURCE_DIR) + "/tests/data/studio_short.mkv";
  const SplitOutput track = run_split("track --source \"replay://" + clip +
                                          "?pace=asap\" --stats-every 0 --max-frames 5 --config " +
                                          kStudioDir + "/tracking.json",
                                      dir);
  ASSERT_EQ(track.status, 0) << track.err;
  std::istringstream lines(track.out);
  std::size_t n = 0;
  for (std::string line; std::getline(lines, line); ++n)
    EXPECT_EQ(line.front(), '{') << line;
  EXPECT_GT(n, 0u);
  const SplitOutput capture = run_split(
      "capture synth --scene " + kScene + " --grid 2x1x2 --res 8x4 --spp 1 --out " + dir + "/p",
      dir);
  ASSERT_EQ(capture.status, 0) << capture.err;
  EXPECT_EQ(capture.out, "");
  EXPECT_NE(capture.err.find("[info]"), std::string::npos) << capture.err;
}

}  // namespace

namespace {

// Simulated photographs through the three probe commands, and the errors a user meets first.
TEST(Cli, ProbeResponseMergeUnwrapFromSimulatedPhotographs) {
  const std::string dir = temp_dir("probe-photos");
  const Output photos =
      run("capture synth --scene " + kScene + " --at 0.3,1.0,0.2 --photos mirror-ball " +
          "--photo-size 64 --spp 2 --out " + dir + "/photos");
  ASSERT_EQ(photos.status, 0) << photos.text;
  const Output response =
      run("probe response --stack " + dir + "/photos --out " + dir + "/response.json");
  ASSERT_EQ(response.status, 0) << response.text;
  EXPECT_NE(response.text.find("fit: "), std::string::npos) << response.text;
  const Output merge = run("probe merge --stack " + dir + "/photos --response " + dir +
                           "/response.json --out " + dir + "/camera.exr");
  ASSERT_EQ(merge.status, 0) << merge.text;
  EXPECT_NE(merge.text.find("dynamic range recovered"), std::string::npos) << merge.text;
  const Output unwrap = run("probe unwrap --image " + dir +
                            "/camera.exr --view-dir 0,0,-1 --ball 32,32,28.8 --res 32x16 --out " +
                            dir + "/probe.exr");
  ASSERT_EQ(unwrap.status, 0) << unwrap.text;
  EXPECT_TRUE(std::filesystem::exists(dir + "/probe.exr"));
  EXPECT_TRUE(std::filesystem::exists(dir + "/probe.mask.png"));

  const Output one = run("probe merge --images " + dir + "/photos/photo_0.png --exposure-times " +
                         "1/60 --out " + dir + "/one.exr");
  EXPECT_NE(one.status, 0);
  EXPECT_NE(one.text.find("at least two exposures"), std::string::npos) << one.text;
  const Output times = run("probe merge --images " + dir + "/photos/photo_0.png," + dir +
                           "/photos/photo_1.png --out " + dir + "/t.exr");
  EXPECT_NE(times.status, 0);
  EXPECT_NE(times.text.find("--exposure-times: missing"), std::string::npos) << times.text;
  const Output big = run("probe unwrap --image " + dir +
                         "/camera.exr --view-dir 0,0,-1 --ball 32,32,60 --out " + dir + "/b.exr");
  EXPECT_NE(big.status, 0);
  EXPECT_NE(big.text.find("camera.exr: the ball"), std::string::npos) << big.text;
  EXPECT_FALSE(std::filesystem::exists(dir + "/one.exr"));
  EXPECT_FALSE(std::filesystem::exists(dir + "/b.exr"));
  EXPECT_FALSE(std::filesystem::exists(dir + "/b.mask.png"));
}

// tilf capture probes: how a session's positions and exposures are asked for, and the errors a
// user meets before any frame is taken (no camera on this machine).
TEST(Cli, CaptureProbesPoseAndExposureOptionsAreChecked) {
  const std::string dir = temp_dir("capture-probes");
  const std::string common = "capture probes --view-dir 0,0,-1 --out " + dir + "/out ";
  const auto fails_with = [&](const std::string& args, const std::string& what) {
    const Output o = run(common + args);
    EXPECT_NE(o.status, 0) << args;
    EXPECT_NE(o.text.find(what), std::string::npos) << args << "\n" << o.text;
  };
  fails_with("--source replay://" + dir, "--at or --pose tag:ID is needed");
  fails_with("--source replay://" + dir + " --at 0,1,0 --pose tag:3", "exclude each other");
  fails_with("--source replay://" + dir + " --pose marker:3", "--pose must be tag:ID");
  fails_with("--source replay://" + dir + " --pose tag:x3", "'x3' is not a tag id");
  fails_with("--source replay://" + dir + " --pose tag:3", "needs --tracking");
  fails_with("--source v4l2:///dev/video_tilf_none --exposure 1/60 --at 0,1,0",
             "V4L2 device /dev/video_tilf_none: cannot open");
  fails_with("--source v4l2:///dev/video_tilf_none --exposure 1/0 --at 0,1,0", "--exposure");
  EXPECT_FALSE(std::filesystem::exists(dir + "/out/probes.json"));
}

}  // namespace
