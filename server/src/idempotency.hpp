#pragma once
// Idempotency-Key on POST /v1/changes: a client that lost the answer to a change retries with
// the same key and gets the first answer again instead of a second event. Answers are kept
// for a window (and at most `capacity` of them); a key sent again with another body is
// refused, and a retry that arrives while the first is still being stored waits for it.
#include <chrono>
#include <condition_variable>
#include <cstddef>
#include <deque>
#include <map>
#include <mutex>
#include <optional>
#include <string>
#include <string_view>

namespace tilf::server {

struct StoredAnswer {
  int status = 0;
  std::string body;      // JSON
  std::string location;  // the Location header, "" if none
};

class IdempotencyCache {
 public:
  IdempotencyCache(std::chrono::seconds window, std::size_t capacity)
      : window_(window), capacity_(capacity) {}

  // A key is 1..128 printable ASCII characters.
  static bool valid_key(std::string_view key);

  enum class Claim { First, Replay, Mismatch };
  // Claims key for a request with this body: First (the caller answers, then calls finish()
  // or abandon()), Replay (answer is the first request's), or Mismatch (the key was used for
  // another body). Waits while the key's first request is in progress.
  Claim claim(const std::string& key, const std::string& body, StoredAnswer& answer);
  void finish(const std::string& key, StoredAnswer answer);  // the first answer, to replay
  void abandon(const std::string& key);  // the first request failed: a retry is a first again

 private:
  struct Entry {
    std::string body;
    std::optional<StoredAnswer> answer;  // unset while in progress
    std::chrono::steady_clock::time_point stored;
  };
  void expire(std::chrono::steady_clock::time_point now);

  const std::chrono::seconds window_;
  const std::size_t capacity_;
  std::mutex mutex_;
  std::condition_variable done_;
  std::map<std::string, Entry, std::less<>> entries_;
  std::deque<std::string> order_;  // keys by first use, for expiry
};

}  // namespace tilf::server
