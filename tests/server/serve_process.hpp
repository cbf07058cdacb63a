#pragma once
// `tilf serve` as a child process for the tests (serve_test.cpp, pg_test.cpp): the studio ILF
// saved to a file, the process with its log, its port from the line it prints, signals.
#include <signal.h>
#include <sys/wait.h>
#include <tilf/ilf/ilf_file.hpp>

#include <chrono>
#include <fstream>
#include <string>
#include <thread>
#include <vector>

#include "api_fixture.hpp"
#include "spawn.hpp"

namespace tilf::server::test {

// A `tilf serve` child with its output in a log file.
class ServeProcess {
 public:
  ServeProcess(const std::filesystem::path& dir, const std::filesystem::path& ilf,
               const std::string& db, const std::string& tag,
               const std::vector<std::string>& extra = {})
      : log_(dir / ("serve-" + tag + ".log")) {
    std::vector<std::string> args = {TILF_EXE,  "serve",          "--ilf",     ilf.string(),
                                     "--scene", kStudio.string(), "--db",      db,
                                     "--bind",  "127.0.0.1:0",    "--upoints", "256"};
    args.insert(args.end(), extra.begin(), extra.end());
    pid_ = spawn_into(std::move(args), log_, true);
  }
  ~ServeProcess() {
    if (pid_ > 0) {
      kill(pid_, SIGKILL);
      waitpid(pid_, nullptr, 0);
    }
  }

  std::string log() const {
    std::ifstream in(log_);
    return {std::istreambuf_iterator<char>(in), {}};
  }

  // The port from the "tilf serving http://127.0.0.1:PORT/v1" line (0 if it died first).
  int wait_for_port(std::chrono::seconds timeout) {
    static const std::string kLine = "tilf serving http://127.0.0.1:";
    const auto end = std::chrono::steady_clock::now() + timeout;
    while (std::chrono::steady_clock::now() < end) {
      const std::string text = log();
      if (const auto at = text.find(kLine); at != std::string::npos) {
        const auto digits = at + kLine.size();
        const auto stop = text.find("/v1", digits);
        if (stop != std::string::npos) return std::stoi(text.substr(digits, stop - digits));
      }
      int status = 0;
      if (waitpid(pid_, &status, WNOHANG) == pid_) {
        pid_ = -1;
        return 0;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    return 0;
  }

  void signal(int sig) const { kill(pid_, sig); }
  // The exit status after a signal, or -1 on timeout.
  int wait_exit(std::chrono::seconds timeout) {
    const auto end = std::chrono::steady_clock::now() + timeout;
    while (std::chrono::steady_clock::now() < end) {
      int status = 0;
      if (waitpid(pid_, &status, WNOHANG) == pid_) {
        pid_ = -1;
        return status;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    return -1;
  }

 private:
  std::filesystem::path log_;
  pid_t pid_ = -1;
};

inline std::filesystem::path saved_ilf(const std::filesystem::path& dir) {
  const std::filesystem::path path = dir / "studio.tilf";
  ilf::save_ilf(path, *studio().ilf);
  return path;
}

inline httplib::Client client_on(int port) {
  httplib::Client c("127.0.0.1", port);
  c.set_tcp_nodelay(true);
  c.set_read_timeout(30, 0);
  c.set_connection_timeout(2, 0);
  return c;
}

}  // namespace tilf::server::test
