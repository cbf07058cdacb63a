#pragma once
// Another process's hold on the timeline's database, as the tests need it: a second SQLite
// connection that takes the write lock (BEGIN EXCLUSIVE) until release() or destruction, so
// that the timeline's commits wait out their busy timeout and fail.
#include <gtest/gtest.h>
#include <sqlite3.h>

#include <filesystem>
#include <string>

namespace tilf::test {

class SqliteLock {
 public:
  explicit SqliteLock(const std::filesystem::path& db) {
    if (sqlite3_open(db.c_str(), &db_) != SQLITE_OK) ADD_FAILURE() << sqlite3_errmsg(db_);
    exec("BEGIN EXCLUSIVE");
    held_ = true;
  }
  ~SqliteLock() {
    release();
    sqlite3_close(db_);
  }
  SqliteLock(const SqliteLock&) = delete;
  SqliteLock& operator=(const SqliteLock&) = delete;

  void release() {
    if (held_) exec("ROLLBACK");
    held_ = false;
  }

 private:
  void exec(const char* sql) {
    char* err = nullptr;
    if (sqlite3_exec(db_, sql, nullptr, nullptr, &err) != SQLITE_OK)
      ADD_FAILURE() << sql << ": " << (err != nullptr ? err : "?");
    sqlite3_free(err);
  }
  sqlite3* db_ = nullptr;
  bool held_ = false;
};

}  // namespace tilf::test
