// Idempotency keys of POST /v1/changes (idempotency.hpp).
#include "idempotency.hpp"

#include <algorithm>

namespace tilf::server {

bool IdempotencyCache::valid_key(std::string_view key) {
  return !key.empty() && key.size() <= 128 &&
         std::all_of(key.begin(), key.end(), [](char c) { return c > 0x20 && c < 0x7f; });
}

void IdempotencyCache::expire(std::chrono::steady_clock::time_point now) {
  while (!order_.empty()) {
    const auto it = entries_.find(order_.front());
    if (it == entries_.end()) {
      order_.pop_front();
      continue;
    }
    const bool old = it->second.answer && now - it->second.stored > window_;
    if (!old && entries_.size() <= capacity_) break;
    if (!it->second.answer) break;  // in progress: never dropped under its waiter
    entries_.erase(it);
    order_.pop_front();
  }
}

IdempotencyCache::Claim IdempotencyCache::claim(const std::string& key, const std::string& body,
                                                StoredAnswer& answer) {
  std::unique_lock lock(mutex_);
  expire(std::chrono::steady_clock::now());
  for (;;) {
    const auto it = entries_.find(key);
    if (it == entries_.end()) {
      entries_[key] = Entry{body, std::nullopt, {}};
      order_.push_back(key);
      return Claim::First;
    }
    if (it->second.body != body) return Claim::Mismatch;
    if (it->second.answer) {
      answer = *it->second.answer;
      return Claim::Replay;
    }
    done_.wait(lock);  // the first is being stored; its answer (or abandon) wakes us
  }
}

void IdempotencyCache::finish(const std::string& key, StoredAnswer answer) {
  {
    const std::lock_guard lock(mutex_);
    const auto it = entries_.find(key);
    if (it == entries_.end()) return;
    it->second.answer = std::move(answer);
    it->second.stored = std::chrono::steady_clock::now();
  }
  done_.notify_all();
}

void IdempotencyCache::abandon(const std::string& key) {
  {
    const std::lock_guard lock(mutex_);
    entries_.erase(key);
  }
  done_.notify_all();
}

}  // namespace tilf::server
