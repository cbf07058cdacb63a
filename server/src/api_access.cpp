// Who may call what, judged from a request's head before its body is read (docs/api.md,
// "Security"): the bearer token, the Host and Origin that browsers send (a web page on the
// same machine must not be able to post changes, and DNS rebinding must not let it read
// answers), and the media type of a body.
#include <algorithm>
#include <cctype>

#include "api_internal.hpp"

namespace tilf::server {
namespace {

std::string lower(std::string_view s) {
  std::string out(s);
  std::transform(out.begin(), out.end(), out.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return out;
}

// Constant time in the token's length, so that timing does not reveal a matching prefix.
bool same_token(std::string_view given, const std::string& token) {
  unsigned diff = given.size() == token.size() ? 0u : 1u;
  for (std::size_t i = 0; i < token.size(); ++i)
    diff |= static_cast<unsigned>(token[i] ^ (i < given.size() ? given[i] : 0));
  return diff == 0;
}

Refusal unauthorized(const std::string& message) {
  return {401, "unauthorized", "Authorization", message};
}

// "Authorization: Bearer <token>"; the scheme is case-insensitive (RFC 9110 §11.1).
std::optional<Refusal> check_token(const RequestHead& head, const std::string& token) {
  const std::string* header = head.header("Authorization");
  if (header == nullptr || header->empty()) return unauthorized("this call needs a bearer token");
  const auto space = header->find(' ');
  if (space == std::string::npos || lower(header->substr(0, space)) != "bearer")
    return unauthorized("the Authorization scheme must be Bearer");
  std::string_view given = std::string_view(*header).substr(space);
  while (!given.empty() && given.front() == ' ')
    given.remove_prefix(1);
  if (!same_token(given, token)) return unauthorized("the bearer token is not valid");
  return std::nullopt;
}

// Host header forms accepted on a connection to local: the loopback names, the address the
// client connected to (an IP literal cannot be rebound), the bound host and --allow-host.
bool host_allowed(const std::string& host_header, const AccessRules& rules, const Endpoint& local) {
  if (local.address.empty()) return true;  // not an IP socket (in-process socket pair)
  const std::string host = lower(host_header);
  const std::string port = std::to_string(local.port);
  const auto matches = [&](const std::string& name) {
    return host == name + ":" + port || (local.port == 80 && host == name);
  };
  const std::string local_name =
      local.address.find(':') != std::string::npos ? "[" + local.address + "]" : local.address;
  if (matches("localhost") || matches("127.0.0.1") || matches("[::1]") || matches(local_name))
    return true;
  if (!rules.bound_host.empty() && matches(rules.bound_host)) return true;
  for (const std::string& allowed : rules.allowed_hosts) {
    if (host == allowed || matches(allowed)) return true;
  }
  return false;
}

bool origin_allowed(const std::string& origin_header, const RequestHead& head,
                    const AccessRules& rules) {
  const std::string origin = lower(origin_header);
  for (const std::string& allowed : rules.allowed_origins)
    if (origin == allowed) return true;
  // Same origin: the page was served by this very host name and port.
  const std::string* host = head.header("Host");
  return host != nullptr &&
         (origin == "http://" + lower(*host) || origin == "https://" + lower(*host));
}

bool is_json_media_type(std::string_view value) {
  const std::string type = lower(value.substr(0, value.find(';')));
  const auto last = type.find_last_not_of(" \t");
  return type.substr(0, last == std::string::npos ? 0 : last + 1) == "application/json";
}

const Route* find_route(const std::vector<Route>& table, std::string_view method,
                        std::string_view path) {
  if (method == "HEAD") method = "GET";
  for (const Route& r : table)
    if (r.method == method && path_matches(r.path, path)) return &r;
  return nullptr;
}

}  // namespace

bool is_loopback_host(std::string_view host) {
  return host == "localhost" || host == "::1" || host.starts_with("127.");
}

AccessRules access_rules(const ApiOptions& options) {
  AccessRules rules;
  rules.token = options.token;
  rules.protect_reads = options.protect_reads;
  const std::string& bound = options.http.host;
  if (bound != "0.0.0.0" && bound != "::" && !bound.empty())
    rules.bound_host = lower(bound.find(':') != std::string::npos ? "[" + bound + "]" : bound);
  for (const std::string& h : options.allowed_hosts)
    rules.allowed_hosts.push_back(lower(h));
  for (const std::string& o : options.allowed_origins)
    rules.allowed_origins.push_back(lower(o));
  return rules;
}

std::optional<Refusal> admit_request(const RequestHead& head, const Endpoint& local,
                                     const AccessRules& rules, const std::vector<Route>& table) {
  const std::string* host = head.header("Host");
  if (host == nullptr || head.count("Host") > 1) {
    if (head.version == "HTTP/1.1")
      return Refusal{400, "bad_request", "Host", "HTTP/1.1 requests need one Host header"};
  } else if (!host_allowed(*host, rules, local)) {
    return Refusal{421, "misdirected_request", "Host",
                   "Host: this service does not answer for that name (see --allow-host)"};
  }
  if (const std::string* origin = head.header("Origin");
      origin != nullptr && !origin_allowed(*origin, head, rules)) {
    return Refusal{403, "forbidden_origin", "Origin",
                   "Origin: requests from other web origins are refused (see --allow-origin)"};
  }
  const bool has_body = head.chunked || head.content_length.value_or(0) > 0;
  if (has_body) {
    const std::string* type = head.header("Content-Type");
    if (type == nullptr || !is_json_media_type(*type))
      return Refusal{415, "unsupported_media_type", "Content-Type",
                     "Content-Type: a request body must be application/json"};
  }
  const Route* route = find_route(table, head.method, head.path());
  if (route != nullptr && rules.token &&
      (route->access == Access::Write || (route->access == Access::Read && rules.protect_reads))) {
    return check_token(head, *rules.token);
  }
  return std::nullopt;
}

}  // namespace tilf::server
