#include "session_store.hpp"

namespace tilf::server {
namespace {

// Nothing to hold: no other process could run the session.
class SoloLease final : public SessionLease {
 public:
  Verdict publish(const SessionRecord&) override { return Verdict::Run; }
  void finish(const SessionRecord&) override {}
};

class SoloSessionStore final : public SessionStore {
 public:
  bool shared() const override { return false; }
  const std::string& owner() const override { return owner_; }
  std::unique_ptr<SessionLease> create(const SessionRecord&) override {
    return std::make_unique<SoloLease>();
  }
  std::vector<SessionInfo> list() const override { return {}; }
  std::optional<SessionInfo> get(const std::string&) const override { return std::nullopt; }
  bool request_stop(const std::string&) override { return false; }
  std::vector<Orphan> orphans(std::size_t, const std::set<std::string>&) override { return {}; }

 private:
  const std::string owner_;  // "": alone, a session names no owner
};

}  // namespace

std::unique_ptr<SessionStore> solo_session_store() {
  return std::make_unique<SoloSessionStore>();
}

}  // namespace tilf::server
