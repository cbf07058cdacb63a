#pragma once
// The one parser for JSON text from outside the process: HTTP bodies, files, stored events.
// It refuses, while parsing, what nlohmann would accept but the project must not hold:
// - nesting deeper than JsonLimits::max_depth, before any deeper value is built (nlohmann's
//   copy, dump and comparison recurse: a body nested 10^6 deep overflows the stack);
// - duplicate keys (nlohmann silently keeps the last one).
#include <tilf/render/field_error.hpp>

#include <nlohmann/json.hpp>

#include <cstddef>
#include <string>
#include <string_view>

namespace tilf {

struct JsonLimits {
  int max_depth = 64;  // objects and arrays open at once; the document's root is depth 1
};

// A FieldError: field() is the JSON path of the offending value ("lights[0].x[0]", "" for the
// document as a whole), message() the reason ("duplicate key", "nesting deeper than 64",
// "invalid JSON: parse error at line 1, column 12: ...").
class JsonError : public FieldError {
 public:
  JsonError(const std::string& field, const std::string& message, bool malformed, std::size_t byte)
      : FieldError(field, message), malformed_(malformed), byte_(byte) {}
  // The text is not JSON at all (syntax); otherwise it is JSON the project refuses (too deep,
  // a duplicate key, a number beyond double such as 1e999).
  bool malformed() const { return malformed_; }
  // A syntax error's byte offset (0 for the others), for a message that must not quote the
  // text: nlohmann's syntax messages do ("last read: '...'").
  std::size_t byte() const { return byte_; }

 private:
  bool malformed_;
  std::size_t byte_;
};

nlohmann::json parse_json(std::string_view text, const JsonLimits& limits = {});

}  // namespace tilf
