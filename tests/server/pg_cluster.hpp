#pragma once
// A throwaway PostgreSQL cluster for one test binary (deploy/tools/pg_scratch.sh: initdb once,
// the server as the postgres user when the tests run as root, its socket in a private folder,
// no TCP), with a database per test, and the crash and restart the tests inflict on it.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <cstdio>
#include <filesystem>
#include <stdexcept>
#include <string>
#include <vector>

#include "spawn.hpp"
#include "studio_capture.hpp"

namespace tilf::server::test {

class PgCluster {
 public:
  PgCluster()
      : dir_(std::filesystem::path("/tmp") / ("tilf-pg-" + std::to_string(::getpid()))),
        port_(std::to_string(40000 + ::getpid() % 20000)) {
    std::filesystem::remove_all(dir_);
    script("init");
    start();
  }
  ~PgCluster() {
    try {
      script("kill");
    } catch (const std::exception&) {
      // stopped already
    }
    std::filesystem::remove_all(dir_);
  }
  PgCluster(const PgCluster&) = delete;
  PgCluster& operator=(const PgCluster&) = delete;

  // A fresh database's URL.
  std::string database(const std::string& name) const { return script("db", name); }
  // A URL no server answers: the same socket folder, another port.
  std::string unreachable() const {
    return "postgresql://tilf@/tilf?host=" + dir_.string() + "&port=1";
  }
  void start() const { script("start"); }
  void crash() const { script("kill"); }  // pg_ctl stop -m immediate

 private:
  // Runs the script; its stdout without the newline. Throws when it fails.
  std::string script(const std::string& what, const std::string& arg = "") const {
    const std::filesystem::path out = dir_.string() + "-" + what + ".out";
    const std::string tool = (kRoot / "deploy/tools/pg_scratch.sh").string();
    std::vector<std::string> args = {tool, dir_.string(), port_, what};
    if (!arg.empty()) args.push_back(arg);
    const pid_t pid = spawn_into(std::move(args), out, false);
    int status = -1;
    waitpid(pid, &status, 0);
    std::ifstream in(out);
    std::string text((std::istreambuf_iterator<char>(in)), {});
    std::filesystem::remove(out);
    while (!text.empty() && text.back() == '\n')
      text.pop_back();
    if (!WIFEXITED(status) || WEXITSTATUS(status) != 0)
      throw std::runtime_error("pg_scratch.sh " + what + " failed (" + std::to_string(status) +
                               ")");
    return text;
  }

  std::filesystem::path dir_;
  std::string port_;
};

}  // namespace tilf::server::test
