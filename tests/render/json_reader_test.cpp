// The shared JSON reader (json_reader.hpp): every error a FieldError at the exact JSON path,
// each number rounded once to the precision its caller stores. Its parser's refusals
// (duplicate keys, depth) are json_parse_test.cpp's.
#include <gtest/gtest.h>
#include <tilf/render/json_reader.hpp>

#include <cstdint>
#include <functional>
#include <limits>
#include <string>

namespace tilf::json_reader {
namespace {

// The FieldError read throws, or a failure when it throws none.
FieldError error_of(const std::function<void()>& read) {
  try {
    read();
  } catch (const FieldError& e) {
    return e;
  }
  ADD_FAILURE() << "accepted";
  return FieldError("", "");
}

TEST(JsonReader, ErrorsNameTheNestedField) {
  const json doc = parse_json(R"({"rig": {"probes": [{"at": [0, 1, 2]}, {"at": [0, "x", 2]}]}})");
  const JsonObject root(doc, "");
  const FieldError e = error_of([&] {
    const json& probes = root.object("rig").array("probes");
    for (std::size_t i = 0; i < probes.size(); ++i)
      JsonObject(probes[i], field_index("rig.probes", i)).vec3("at");
  });
  EXPECT_EQ(e.field(), "rig.probes[1].at[1]");
  EXPECT_EQ(e.message(), "must be a number (got \"x\")");
  EXPECT_EQ(error_of([&] { root.object("rig").string("name"); }).field(), "rig.name");
  EXPECT_EQ(error_of([&] { root.object("rig").string("name"); }).message(),
            "missing (it is required)");
}

TEST(JsonReader, FloatsMustFitAndRoundOnceFromTheParsedDouble) {
  const json doc = parse_json(R"({"fits": 0.1, "huge": 3.5e38, "big": 3.4e38, "low": -0.5})");
  const JsonObject o(doc, "");
  EXPECT_EQ(o.number("fits"), static_cast<float>(0.1));
  EXPECT_EQ(o.number("big"), static_cast<float>(3.4e38));
  const FieldError huge = error_of([&] { o.number("huge"); });
  EXPECT_EQ(huge.field(), "huge");
  EXPECT_NE(huge.message().find("single-precision"), std::string::npos) << huge.what();
  // Doubles keep the parsed value, range checks and all.
  EXPECT_EQ(o.number_double("fits"), 0.1);
  EXPECT_EQ(o.number_double("huge"), 3.5e38);
  EXPECT_EQ(error_of([&] { o.number_double("low", kNonNegative); }).message(),
            "must be >= 0 (got -0.5)");
  EXPECT_EQ(o.number_double_or("absent", 2.5), 2.5);
}

TEST(JsonReader, IntegersAreExactAndInTheirTypesRange) {
  const json doc = parse_json(R"({"n": 7, "two": 2.0, "half": 2.5, "past_2^53": 1e17,
      "big": 3000000000, "neg": -1, "seed": 18446744073709551615})");
  const JsonObject o(doc, "");
  EXPECT_EQ(o.integer("n"), 7);
  EXPECT_EQ(o.integer("two"), 2);
  EXPECT_EQ(o.integer_or("absent", 5), 5);
  EXPECT_EQ(o.integer<std::uint64_t>("seed"), std::numeric_limits<std::uint64_t>::max());
  EXPECT_EQ(o.integer<std::int64_t>("big"), 3'000'000'000);
  EXPECT_EQ(error_of([&] { o.integer("half"); }).message(), "must be an integer (got 2.5)");
  // A float that large may have lost digits on parsing: not an exact integer.
  EXPECT_EQ(error_of([&] { o.integer<std::int64_t>("past_2^53"); }).field(), "past_2^53");
  EXPECT_EQ(error_of([&] { o.integer("big"); }).message(),
            "must be an integer in [-2147483648, 2147483647] (got 3000000000)");
  EXPECT_EQ(error_of([&] { o.integer<std::uint32_t>("neg"); }).field(), "neg");
  EXPECT_EQ(error_of([&] { o.integer<std::int64_t>("seed"); }).field(), "seed");
  EXPECT_EQ(error_of([&] {
              o.integer("n", {0.0, false, 5.0, false});
            }).message(),
            "must be in [0, 5] (got 7)");
}

TEST(JsonReader, UnknownKeysSuggestTheNearestAllowedOne) {
  const json doc = parse_json(R"({"light": {"raduis": 1}})");
  const JsonObject light = JsonObject(doc, "").object("light");
  const FieldError typo = error_of([&] { light.allow({"radius", "position"}, "a sphere"); });
  EXPECT_EQ(typo.field(), "light.raduis");
  EXPECT_EQ(typo.message(), "unknown key for a sphere (did you mean 'radius'?)");
  const FieldError far = error_of([&] { light.allow({"on", "id"}); });
  EXPECT_EQ(far.message(), "unknown key (allowed: on id)");
}

}  // namespace
}  // namespace tilf::json_reader
