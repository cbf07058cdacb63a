#include <gtest/gtest.h>
#include "test_scenes.hpp"

#include <tilf/render/progress.hpp>
#include <tilf/render/renderer.hpp>

#include <cstdio>
#include <string>

namespace tilf {
namespace {

// A render advances its Progress by exactly the samples it takes, from every worker thread.
TEST(Progress, ARenderCountsEverySampleItTakes) {
  Scene sc = test::floor_scene(0.5f);
  sc.lights.push_back(test::point_light("bulb", Vec3(0, 2, 0), 10.0f, 0.05f));
  const EmbreeDevice device;
  const RenderScene rs(device, sc);
  const BlackIncidentLight black;
  const PathTracer tracer(rs, black);
  const Camera cam = Camera::look_at(Vec3(0, 3, 4), Vec3(0), Vec3(0, 1, 0), glm::radians(50.0f));
  Progress progress;
  RenderSettings s;
  s.width = 37;  // not a multiple of the tile
  s.height = 21;
  s.tile = 8;
  s.progress = &progress;
  progress.expect(37 * 21 * 5);
  ProgressiveRender render(tracer, cam, s);
  render.add_samples(2);
  EXPECT_EQ(progress.done(), 37u * 21u * 2u);
  render.add_samples(3);
  EXPECT_EQ(progress.done(), progress.total());
}

// The text: the share done, the rate with its prefix, the time left (or taken, at the end),
// and the bar a terminal gets.
TEST(Progress, TextShowsTheShareTheRateAndTheTimeLeft) {
  EXPECT_EQ(progress_text("render ref", "samples", 0, 100, 0.0, 0), "render ref    0%");
  EXPECT_EQ(progress_text("render ref", "samples", 2500000, 10000000, 2.0, 0),
            "render ref   25%  1.2 Msamples/s  0:06 left");
  EXPECT_EQ(progress_text("capture synth", "samples", 300, 300, 75.0, 0),
            "capture synth  100%  4.0 samples/s  1:15");
  EXPECT_EQ(progress_text("x", "probes", 1, 4, 1.0, 8),
            "x  [##------]   25%  1.0 probes/s  0:03 left");
  EXPECT_EQ(progress_text("x", "u", 5, 0, 1.0, 0), "x    0%  5.0 u/s  0:01");  // no total known
}

// Off a terminal, a line every period and one at the end.
TEST(Progress, LineReportsOffATerminalEveryPeriodAndAtTheEnd) {
  std::FILE* out = std::tmpfile();
  ASSERT_NE(out, nullptr);
  Progress progress;
  progress.expect(10);
  {
    const ProgressLine line("work", "units", progress, out, std::chrono::milliseconds(20));
    progress.advance(4);
    std::this_thread::sleep_for(std::chrono::milliseconds(110));
    progress.advance(6);
  }
  std::rewind(out);
  std::string text;
  for (int c; (c = std::fgetc(out)) != EOF;)
    text += static_cast<char>(c);
  std::fclose(out);
  EXPECT_NE(text.find("work   40%"), std::string::npos) << text;
  EXPECT_NE(text.rfind("work  100%"), std::string::npos) << text;
  EXPECT_EQ(text.find('\r'), std::string::npos);  // no terminal, no redrawing
  EXPECT_EQ(text.back(), '\n');
}

}  // namespace
}  // namespace tilf
