#include <gtest/gtest.h>
#include <tilf/tracking/change_detector.hpp>

namespace tilf::tracking {
namespace {

ChangeThresholds thresholds() {
  ChangeThresholds t;
  t.position = 0.02f;
  t.direction_deg = 3.0f;
  t.intensity = 0.05f;
  t.confirm_frames = 2;
  t.settle_frames = 4;
  t.lost_frames = 3;
  t.noise_factor = 0.0f;  // fixed thresholds: the tests below are about their logic
  return t;
}

LightObservation at(Vec3 p, float intensity = 1.0f, bool on = true) {
  LightObservation o;
  o.position = p;
  o.direction = Vec3(0, -1, 0);
  o.intensity = intensity;
  o.on = on;
  return o;
}

struct Sequence {
  ChangeDetector d{{"a"}, thresholds()};
  std::int64_t frame = 0;
  std::vector<TrackerEvent> step(const std::optional<LightObservation>& o) {
    const std::int64_t f = frame++;
    return d.update(f * 1000, f, {o});
  }
};

TEST(ChangeDetector, FirstStateAfterConfirmationThenQuietWhileStill) {
  Sequence r;
  EXPECT_TRUE(r.step(at({0, 0, 0})).empty());
  const auto ev = r.step(at({0.002f, 0, 0}));
  ASSERT_EQ(ev.size(), 1u);
  EXPECT_EQ(ev[0].kind, TrackerEvent::Kind::Change);
  EXPECT_NEAR(ev[0].state.position->x, 0.001f, 1e-6f);  // mean of the confirming frames
  // Jitter within the thresholds: nothing (the settle refinement is below settle_fraction).
  for (int i = 0; i < 20; ++i)
    EXPECT_TRUE(
        r.step(at({0.001f + (i % 2 ? 0.004f : -0.004f), 0, 0}, 1.0f + (i % 2 ? 0.02f : -0.02f)))
            .empty());
}

TEST(ChangeDetector, ThresholdsAndConfirmation) {
  Sequence r;
  r.step(at({0, 0, 0}));
  r.step(at({0, 0, 0}));
  // One frame beyond the position threshold is an outlier, not a change.
  EXPECT_TRUE(r.step(at({0.05f, 0, 0})).empty());
  EXPECT_TRUE(r.step(at({0, 0, 0})).empty());
  // Two consecutive frames: a change, emitted with the second.
  EXPECT_TRUE(r.step(at({0.05f, 0, 0})).empty());
  auto ev = r.step(at({0.05f, 0, 0}));
  ASSERT_EQ(ev.size(), 1u);
  EXPECT_NEAR(ev[0].state.position->x, 0.05f, 1e-6f);
  // Intensity: 4 % is below the 5 % threshold, 10 % is above.
  EXPECT_TRUE(r.step(at({0.05f, 0, 0}, 1.04f)).empty());
  EXPECT_TRUE(r.step(at({0.05f, 0, 0}, 1.04f)).empty());
  EXPECT_TRUE(r.step(at({0.05f, 0, 0}, 1.10f)).empty());
  ev = r.step(at({0.05f, 0, 0}, 1.10f));
  ASSERT_EQ(ev.size(), 1u);
  EXPECT_NEAR(*ev[0].state.intensity, 1.10f, 1e-6f);
  // Direction: 5 degrees is beyond 3.
  LightObservation turned = at({0.05f, 0, 0}, 1.1f);
  turned.direction = glm::normalize(Vec3(std::tan(glm::radians(5.0f)), -1, 0));
  EXPECT_TRUE(r.step(turned).empty());
  EXPECT_EQ(r.step(turned).size(), 1u);
  // Switching off keeps the last intensity and reports on = false.
  EXPECT_TRUE(r.step(at({0.05f, 0, 0}, 0.0f, false)).empty());
  ev = r.step(at({0.05f, 0, 0}, 0.0f, false));
  ASSERT_EQ(ev.size(), 1u);
  EXPECT_FALSE(*ev[0].state.on);
  EXPECT_NEAR(*ev[0].state.intensity, 1.10f, 1e-6f);
}

TEST(ChangeDetector, SettleRefinesOnceAfterAMove) {
  Sequence r;
  r.step(at({0, 0, 0}));
  r.step(at({0, 0, 0}));
  r.step(at({0.030f, 0, 0}));
  ASSERT_EQ(r.step(at({0.040f, 0, 0})).size(), 1u);  // emitted at the mean, 0.035
  // Still at 0.042 (0.7 cm from the emitted state: within threshold, above settle_fraction).
  int settled = 0;
  for (int i = 0; i < 12; ++i) {
    for (const auto& e : r.step(at({0.042f, 0, 0}))) {
      EXPECT_TRUE(e.settled);
      EXPECT_NEAR(e.state.position->x, 0.042f, 1e-5f);
      ++settled;
    }
  }
  EXPECT_EQ(settled, 1);
}

TEST(ChangeDetector, HoldsOnLostAndReportsLostAndFound) {
  Sequence r;
  r.step(at({1, 2, 3}));
  r.step(at({1, 2, 3}));
  EXPECT_TRUE(r.step(std::nullopt).empty());
  EXPECT_TRUE(r.step(std::nullopt).empty());
  auto ev = r.step(std::nullopt);
  ASSERT_EQ(ev.size(), 1u);
  EXPECT_EQ(ev[0].kind, TrackerEvent::Kind::Lost);
  EXPECT_NEAR(ev[0].state.position->z, 3.0f, 1e-6f);  // the held state
  EXPECT_TRUE(r.d.lost(0));
  for (int i = 0; i < 10; ++i)
    EXPECT_TRUE(r.step(std::nullopt).empty());  // reported once
  ASSERT_TRUE(r.d.emitted(0));
  EXPECT_NEAR(r.d.emitted(0)->position->x, 1.0f, 1e-6f);
  ev = r.step(at({1, 2, 3}));
  ASSERT_EQ(ev.size(), 1u);
  EXPECT_EQ(ev[0].kind, TrackerEvent::Kind::Found);
  EXPECT_FALSE(r.d.lost(0));
}

TEST(ChangeDetector, NoiseRaisesTheThresholds) {
  ChangeThresholds t = thresholds();
  t.noise_factor = 3.0f;
  ChangeDetector d({"a"}, t);
  std::int64_t f = 0;
  d.update(0, f++, {at({0, 0, 0})});
  d.update(0, f++, {at({0, 0, 0})});
  // ±1.5 cm scatter: below the 2 cm threshold, but 3× its RMS is above it.
  for (int i = 0; i < 30; ++i)
    d.update(0, f++, {at({i % 2 ? 0.015f : -0.015f, 0, 0})});
  EXPECT_GT(d.effective_thresholds(0).position, 0.04f);
  // A 3 cm jump is now inside the noise.
  EXPECT_TRUE(d.update(0, f++, {at({0.03f, 0, 0})}).empty());
  EXPECT_TRUE(d.update(0, f++, {at({0.03f, 0, 0})}).empty());
}

}  // namespace
}  // namespace tilf::tracking
