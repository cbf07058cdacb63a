#include <chrono>
#include <string>

#include <gtest/gtest.h>

#include <tilf/render/json_parse.hpp>
#include <tilf/render/scene_loader.hpp>

namespace tilf {
namespace {

std::string nested_arrays(std::size_t depth) {
  return std::string(depth, '[') + std::string(depth, ']');
}

std::string repeat(const std::string& s, std::size_t n) {
  std::string out;
  for (std::size_t i = 0; i < n; ++i)
    out += s;
  return out;
}

// The error parse_json throws for text, or a test failure when it accepts it.
JsonError refusal(std::string_view text, const JsonLimits& limits = {}) {
  try {
    parse_json(text, limits);
  } catch (const JsonError& e) {
    return e;
  }
  ADD_FAILURE() << "accepted: " << text.substr(0, 200);
  return JsonError("", "", false, 0);
}

TEST(ParseJson, NestingUpToTheLimitIsAccepted) {
  EXPECT_EQ(parse_json(nested_arrays(64)).dump(), nested_arrays(64));
  EXPECT_EQ(parse_json(R"({"a": [1, {"b": 2}]})").dump(), R"({"a":[1,{"b":2}]})");
  EXPECT_EQ(parse_json("3").get<int>(), 3);  // a scalar has no depth
}

TEST(ParseJson, NestingPastTheLimitNamesTheFieldThatOpensTooDeep) {
  const JsonError arrays = refusal(nested_arrays(65));
  EXPECT_EQ(arrays.field(), repeat("[0]", 64));
  EXPECT_EQ(arrays.message(), "nesting deeper than 64");
  EXPECT_FALSE(arrays.malformed());

  // The shape of the crash in POST /v1/changes: root, lights, the light, then x's arrays.
  const std::string body = R"({"lights": [{"id": "panel1", "x": )" + nested_arrays(62) + "}]}";
  const JsonError change = refusal(body);
  EXPECT_EQ(change.field(), "lights[0].x" + repeat("[0]", 61));
  EXPECT_EQ(change.message(), "nesting deeper than 64");

  // The index of the element that opens too deep, not of the first.
  const JsonError later = refusal(R"({"a": [1, 2, {"b": [[]]}]})", JsonLimits{3});
  EXPECT_EQ(later.field(), "a[2].b");
  EXPECT_EQ(later.message(), "nesting deeper than 3");
}

TEST(ParseJson, AMillionLevelsAreRefusedWithoutBuildingThem) {
  // nlohmann's copy, dump and comparison recurse: a value this deep overflows the stack once
  // built, so it must be refused while parsing, and quickly.
  const auto start = std::chrono::steady_clock::now();
  for (const std::string& text :
       {nested_arrays(1'000'000), std::string(1'000'000, '['), repeat(R"({"a":)", 1'000'000)}) {
    const JsonError e = refusal(text);
    EXPECT_EQ(e.message(), "nesting deeper than 64");
    EXPECT_FALSE(e.malformed());
  }
  EXPECT_LT(std::chrono::steady_clock::now() - start, std::chrono::seconds(2));
}

TEST(ParseJson, DuplicateKeysAreRefusedAtTheirPath) {
  const JsonError top = refusal(R"({"t": 1, "t": 2})");
  EXPECT_EQ(top.field(), "t");
  EXPECT_EQ(top.message(), "duplicate key");
  EXPECT_FALSE(top.malformed());
  const JsonError nested =
      refusal(R"({"lights": [{"id": "a"}, {"id": "b", "on": true, "on": false}]})");
  EXPECT_EQ(nested.field(), "lights[1].on");
  // The same key in different objects is no duplicate.
  EXPECT_NO_THROW(parse_json(R"({"a": {"k": 1}, "b": {"k": 2}, "c": [{"k": 3}, {"k": 4}]})"));
}

TEST(ParseJson, SyntaxErrorsAreMalformedAtTheDocument) {
  const JsonError truncated = refusal(R"({"lights": [)");
  EXPECT_TRUE(truncated.malformed());
  EXPECT_EQ(truncated.field(), "");
  EXPECT_EQ(truncated.byte(), 13u);
  EXPECT_NE(truncated.message().find("invalid JSON"), std::string::npos) << truncated.what();
  EXPECT_TRUE(refusal("").malformed());
  EXPECT_TRUE(refusal("NaN").malformed());
  // 1e999 is JSON, but no double holds it.
  const JsonError huge = refusal(R"({"x": 1e999})");
  EXPECT_FALSE(huge.malformed());
  EXPECT_NE(huge.message().find("1e999"), std::string::npos) << huge.what();
}

TEST(ParseJson, ReadsOnlyTheViewItIsGiven) {
  const std::string text = R"({"a": 1}{"b": 2})";
  EXPECT_EQ(parse_json(std::string_view(text).substr(0, 8)).dump(), R"({"a":1})");
}

TEST(ParseJson, IsASceneErrorForTheLoaders) {
  try {
    parse_json(R"({"k": 1, "k": 1})");
    FAIL() << "accepted";
  } catch (const SceneError& e) {
    EXPECT_EQ(std::string(e.what()), "k: duplicate key");
  }
}

}  // namespace
}  // namespace tilf
