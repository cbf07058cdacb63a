#include "pg_connection.hpp"

#include <charconv>
#include <map>

namespace tilf::server {
namespace {

// libpq's messages end with a newline.
std::string pg_trimmed(std::string message) {
  while (!message.empty() && (message.back() == '\n' || message.back() == ' '))
    message.pop_back();
  return message;
}

}  // namespace

std::string PgResult::text(int row, int col) const {
  const char* v = PQgetvalue(r_.get(), row, col);
  return {v, static_cast<std::size_t>(PQgetlength(r_.get(), row, col))};
}

std::int64_t PgResult::integer(int row, int col) const {
  const char* v = PQgetvalue(r_.get(), row, col);
  const char* end = v + PQgetlength(r_.get(), row, col);
  std::int64_t out = 0;
  const auto [ptr, ec] = std::from_chars(v, end, out);
  if (ec != std::errc() || ptr != end || v == end)
    throw TimelineError("timeline: '" + std::string(v, end) + "' is not an integer");
  return out;
}

std::string pg_display_name(const std::string& url) {
  char* error = nullptr;
  PQconninfoOption* parsed = PQconninfoParse(url.c_str(), &error);
  if (parsed == nullptr) {
    const std::string message = pg_trimmed(error != nullptr ? error : "out of memory");
    PQfreemem(error);
    throw TimelineError("not a PostgreSQL URL (" + message + ")");
  }
  const std::unique_ptr<PQconninfoOption, decltype(&PQconninfoFree)> options(parsed,
                                                                             &PQconninfoFree);
  std::map<std::string, std::string> given;
  for (const PQconninfoOption* o = parsed; o->keyword != nullptr; ++o)
    if (o->val != nullptr) given[o->keyword] = o->val;
  std::string out = "postgresql://";
  if (given.contains("user")) out += given["user"] + "@";
  out += given.contains("host")       ? given["host"]
         : given.contains("hostaddr") ? given["hostaddr"]
                                      : "";
  if (given.contains("port")) out += ":" + given["port"];
  out += "/" + (given.contains("dbname") ? given["dbname"] : "");
  return out;
}

PGconn* PgConnection::get() {
  if (conn_ && PQstatus(conn_.get()) == CONNECTION_OK) return conn_.get();
  // The URI's own parameters come after these defaults, so they override them: a bounded wait
  // for an unreachable host, and a name in pg_stat_activity.
  const char* keys[] = {"connect_timeout", "application_name", "dbname", nullptr};
  const char* values[] = {"3", "tilf", url_.c_str(), nullptr};
  conn_.reset(PQconnectdbParams(keys, values, 1));
  if (!conn_) fail("cannot connect (out of memory)");
  if (PQstatus(conn_.get()) != CONNECTION_OK) fail("cannot connect");
  // Notices ("relation already exists, skipping") would go to stderr; errors are thrown.
  PQsetNoticeProcessor(
      conn_.get(), [](void*, const char*) {}, nullptr);
  return conn_.get();
}

PgResult PgConnection::exec(const std::string& sql, const std::vector<std::string>& params) {
  PGconn* c = get();
  std::vector<const char*> values;
  values.reserve(params.size());
  for (const std::string& p : params)
    values.push_back(p.c_str());
  return checked(PQexecParams(c, sql.c_str(), static_cast<int>(values.size()), nullptr,
                              values.data(), nullptr, nullptr, 0));
}

PgResult PgConnection::script(const char* sql) {
  PGconn* c = get();
  return checked(PQexec(c, sql));
}

PgResult PgConnection::checked(PGresult* raw) {
  std::unique_ptr<PGresult, PgClear> r(raw);
  const ExecStatusType status = r ? PQresultStatus(r.get()) : PGRES_FATAL_ERROR;
  if (status != PGRES_COMMAND_OK && status != PGRES_TUPLES_OK) {
    std::string message = r ? PQresultErrorMessage(r.get()) : "";
    if (message.empty()) message = PQerrorMessage(conn_.get());
    if (PQstatus(conn_.get()) != CONNECTION_OK) conn_.reset();
    throw TimelineError("timeline " + name_ + ": " + pg_trimmed(message));
  }
  return PgResult(std::move(r));
}

void PgConnection::fail(const std::string& what) {
  const std::string message = pg_trimmed(conn_ ? PQerrorMessage(conn_.get()) : "");
  conn_.reset();
  throw TimelineError("timeline " + name_ + ": " + what + (message.empty() ? "" : ": ") + message);
}

}  // namespace tilf::server
