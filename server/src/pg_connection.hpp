#pragma once
// One libpq connection, opened on first use and again after it broke, and its results, both
// owned (PQfinish, PQclear). Every failure is a TimelineError naming the store without its
// password. libpq stays inside the PostgreSQL store's translation units.
#include <libpq-fe.h>
#include <tilf/server/timeline.hpp>

#include <memory>
#include <string>
#include <vector>

namespace tilf::server {

struct PgFinish {
  void operator()(PGconn* c) const { PQfinish(c); }
};
struct PgClear {
  void operator()(PGresult* r) const { PQclear(r); }
};

// A result's rows as text (libpq's text format).
class PgResult {
 public:
  explicit PgResult(std::unique_ptr<PGresult, PgClear> r) : r_(std::move(r)) {}
  int rows() const { return PQntuples(r_.get()); }
  std::string text(int row, int col) const;
  std::int64_t integer(int row, int col) const;  // a bigint column; TimelineError if not one

 private:
  std::unique_ptr<PGresult, PgClear> r_;
};

class PgConnection {
 public:
  // url: a libpq URI; name: how messages show it.
  PgConnection(std::string url, std::string name) : url_(std::move(url)), name_(std::move(name)) {}

  // The open connection, connected now if it is not (TimelineError when that fails).
  PGconn* get();
  // One statement with text parameters ($1, $2, …); a failure breaks nothing but this
  // statement, unless the connection itself is lost (then the next use reconnects).
  PgResult exec(const std::string& sql, const std::vector<std::string>& params = {});
  // Statements separated by ';' without parameters, in one round trip; the last one's result.
  PgResult script(const char* sql);
  bool connected() const { return conn_ != nullptr; }
  void drop() { conn_.reset(); }  // the next use connects afresh
  const std::string& name() const { return name_; }

 private:
  [[noreturn]] void fail(const std::string& what);
  PgResult checked(PGresult* raw);  // owned from here; TimelineError unless it succeeded
  std::string url_, name_;
  std::unique_ptr<PGconn, PgFinish> conn_;
};

// The URI as messages may show it: scheme, user, hosts, ports and database, no password nor
// other parameters. Throws TimelineError naming what libpq refused in a malformed one.
std::string pg_display_name(const std::string& url);

}  // namespace tilf::server
