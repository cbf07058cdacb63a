#pragma once
// The Prometheus text exposition format (version 0.0.4), written in one place: metric
// families with their HELP and TYPE lines, samples with escaped label values.
#include <array>
#include <cstdint>
#include <sstream>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace tilf::server {

class PrometheusText {
 public:
  using Labels = std::vector<std::pair<std::string, std::string>>;

  // Starts a family: "# HELP name help" and "# TYPE name type" (counter, gauge, histogram).
  void family(std::string_view name, std::string_view type, std::string_view help) {
    out_ << "# HELP " << name << " " << help << "\n# TYPE " << name << " " << type << "\n";
  }
  template <class Number>
  void sample(std::string_view name, const Labels& labels, Number value) {
    out_ << name;
    if (labels.size() > 0) {
      out_ << "{";
      bool first = true;
      for (const auto& [key, text] : labels) {
        out_ << (first ? "" : ",") << key << "=\"" << escaped(text) << "\"";
        first = false;
      }
      out_ << "}";
    }
    out_ << " " << value << "\n";
  }
  // A family of one unlabelled sample.
  template <class Number>
  void single(std::string_view name, std::string_view type, std::string_view help, Number value) {
    family(name, type, help);
    sample(name, {}, value);
  }
  // The _bucket (cumulative, then +Inf), _sum and _count samples of a histogram, from
  // per-bucket (not cumulative) counts.
  template <std::size_t N>
  void histogram(std::string_view name, const Labels& labels, const std::array<double, N>& bounds,
                 const std::array<std::uint64_t, N>& counts, double sum, std::uint64_t count) {
    const std::string base(name);
    std::uint64_t cumulative = 0;
    for (std::size_t i = 0; i < N; ++i) {
      cumulative += counts[i];
      std::ostringstream le;
      le << bounds[i];
      sample(base + "_bucket", with(labels, "le", le.str()), cumulative);
    }
    sample(base + "_bucket", with(labels, "le", "+Inf"), count);
    sample(base + "_sum", labels, sum);
    sample(base + "_count", labels, count);
  }
  std::string str() const { return out_.str(); }

  // Label values escape backslash, double quote and line feed (the format's rule).
  static std::string escaped(std::string_view text) {
    std::string out;
    out.reserve(text.size());
    for (const char c : text) {
      if (c == '\\' || c == '"') {
        out += '\\';
        out += c;
      } else if (c == '\n') {
        out += "\\n";
      } else {
        out += c;
      }
    }
    return out;
  }

 private:
  static Labels with(Labels labels, std::string key, std::string value) {
    labels.emplace_back(std::move(key), std::move(value));
    return labels;
  }
  std::ostringstream out_;
};

}  // namespace tilf::server
