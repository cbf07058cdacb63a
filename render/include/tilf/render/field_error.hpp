#pragma once
// The one error for a bad value in a JSON document (a scene, a light state, a tracking config,
// a capture sidecar, a request body): field() is the JSON path of the offending value
// ("lights[1].radius", "" for the document as a whole), message() the reason. SceneError and
// TrackingConfigError are this type under the names their APIs document.
#include <stdexcept>
#include <string>

namespace tilf {

class FieldError : public std::runtime_error {
 public:
  FieldError(const std::string& field, const std::string& message)
      : std::runtime_error(field.empty() ? message : field + ": " + message),
        field_(field),
        message_(message) {}
  // The same error located in a file: what() gains the file name, field() stays the JSON path.
  FieldError(const std::string& file, const std::string& field, const std::string& message)
      : std::runtime_error(file + ": " + FieldError(field, message).what()),
        field_(field),
        message_(message) {}
  const std::string& field() const { return field_; }
  const std::string& message() const { return message_; }  // without file and field

 private:
  std::string field_;
  std::string message_;
};

}  // namespace tilf
