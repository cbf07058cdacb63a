// The timeline's store: order, persistence, concurrency, durability under kill -9, refusal of
// foreign files.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>
#include <tilf/server/sqlite_timeline.hpp>

#include <chrono>
#include <csignal>
#include <cstdio>
#include <fstream>
#include <map>
#include <set>
#include <thread>

#include "sqlite_lock.hpp"

namespace tilf::server {
namespace {

class TimelineTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = std::filesystem::temp_directory_path() /
           ("tilf-timeline-" + std::to_string(::getpid()) + "-" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    std::filesystem::remove_all(dir_);
    std::filesystem::create_directories(dir_);
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }
  std::filesystem::path db() const { return dir_ / "timeline.sqlite"; }
  std::filesystem::path dir_;
};

nlohmann::json dim(double intensity) {
  return {{"lights", {{{"id", "spot"}, {"intensity", intensity}}}}};
}

TEST_F(TimelineTest, AppendsInOrderAndPersistsAcrossReopen) {
  {
    SqliteTimeline t(db());
    EXPECT_EQ(t.size(), 0u);
    EXPECT_EQ(t.last_id(), 0);
    for (int i = 0; i < 5; ++i) {
      const TimelineEvent e = t.append(1000 + i, "http", dim(0.1 * i));
      EXPECT_EQ(e.id, i + 1);
      EXPECT_GT(e.received_ns, 0);
    }
  }
  const SqliteTimeline t(db());
  ASSERT_EQ(t.size(), 5u);
  EXPECT_EQ(t.last_id(), 5);
  const auto events = t.after(0, 100);
  ASSERT_EQ(events.size(), 5u);
  for (int i = 0; i < 5; ++i) {
    EXPECT_EQ(events[i].id, i + 1);
    EXPECT_EQ(events[i].t_ns, 1000 + i);
    EXPECT_EQ(events[i].source, "http");
    EXPECT_EQ(events[i].state, dim(0.1 * i));
  }
}

TEST_F(TimelineTest, RangeIsByTimeAndAfterIsByIdWithLimits) {
  SqliteTimeline t(db());
  t.append(300, "a", dim(0.3));
  t.append(100, "b", dim(0.1));  // an earlier time accepted later
  t.append(200, "c", dim(0.2));
  t.append(200, "d", dim(0.25));
  const auto by_time = t.range(100, 250, 10);
  ASSERT_EQ(by_time.size(), 3u);
  EXPECT_EQ(by_time[0].source, "b");
  EXPECT_EQ(by_time[1].source, "c");  // equal times: acceptance order
  EXPECT_EQ(by_time[2].source, "d");
  EXPECT_EQ(t.range(100, 250, 2).size(), 2u);
  EXPECT_TRUE(t.range(400, 500, 10).empty());
  const auto resumed = t.after(2, 10);
  ASSERT_EQ(resumed.size(), 2u);
  EXPECT_EQ(resumed[0].id, 3);
  EXPECT_EQ(t.after(1, 1).size(), 1u);
}

// Concurrent appends are totally ordered, none is lost, and they share syncs (group commit:
// fewer commits than events).
TEST_F(TimelineTest, ConcurrentAppendsAreTotallyOrderedAndComplete) {
  SqliteTimeline t(db());
  constexpr int kThreads = 8, kEach = 40;
  std::vector<std::thread> threads;
  for (int w = 0; w < kThreads; ++w) {
    threads.emplace_back([&t, w] {
      for (int i = 0; i < kEach; ++i)
        t.append(i, "writer/" + std::to_string(w), {{"seq", i}});
    });
  }
  for (auto& th : threads)
    th.join();
  const auto events = t.after(0, 1000);
  ASSERT_EQ(events.size(), static_cast<std::size_t>(kThreads * kEach));
  std::map<std::string, int> next;
  for (std::size_t i = 0; i < events.size(); ++i) {
    EXPECT_EQ(events[i].id, static_cast<std::int64_t>(i + 1));  // no gaps, no duplicates
    // Each writer's events keep their own order.
    EXPECT_EQ(events[i].state.at("seq").get<int>(), next[events[i].source]++);
  }
  const auto stats = t.commit_stats();
  EXPECT_EQ(stats.events, kThreads * kEach);
  EXPECT_LT(stats.commits, stats.events);
  std::printf("group commit: %lld events in %lld commits\n", static_cast<long long>(stats.events),
              static_cast<long long>(stats.commits));
}

// Group commit: one caller writes everything staged before it in one transaction, in ticket
// order; the others collect their events without a commit of their own.
TEST_F(TimelineTest, StagedEventsShareOneCommitInTicketOrder) {
  SqliteTimeline t(db());
  t.append(1, "http", dim(0.1));
  const std::uint64_t a = t.stage(2, "http", dim(0.2));
  const std::uint64_t b = t.stage(3, "session/1", dim(0.3));
  const std::uint64_t c = t.stage(4, "http", dim(0.4));
  EXPECT_EQ(t.size(), 1u);  // staged is not yet stored
  const TimelineEvent last = t.commit(c);
  EXPECT_EQ(t.size(), 4u);
  EXPECT_EQ(t.commit_stats().commits, 2);
  EXPECT_EQ(t.commit_stats().events, 4);
  const TimelineEvent first = t.commit(a), second = t.commit(b);
  EXPECT_EQ(t.commit_stats().commits, 2);  // already durable: no commit of their own
  EXPECT_EQ(first.id, 2);
  EXPECT_EQ(second.id, 3);
  EXPECT_EQ(last.id, 4);
  EXPECT_EQ(second.source, "session/1");
  const auto stored = t.after(0, 10);
  ASSERT_EQ(stored.size(), 4u);
  EXPECT_DOUBLE_EQ(stored[2].state["lights"][0]["intensity"].get<double>(), 0.3);
  EXPECT_EQ(stored[3].t_ns, 4);
}

// An event acknowledged (append returned) before the process is killed is on disk.
TEST_F(TimelineTest, AcknowledgedEventsSurviveKillNine) {
  int pipe_fd[2];
  ASSERT_EQ(::pipe(pipe_fd), 0);
  const pid_t child = ::fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    ::close(pipe_fd[0]);
    SqliteTimeline t(db());
    for (std::int64_t i = 0;; ++i) {
      const TimelineEvent e = t.append(i, "child", dim(static_cast<double>(i)));
      if (::write(pipe_fd[1], &e.id, sizeof e.id) != sizeof e.id) ::_exit(1);
    }
  }
  ::close(pipe_fd[1]);
  std::vector<std::int64_t> acknowledged;
  std::int64_t id = 0;
  while (acknowledged.size() < 60 && ::read(pipe_fd[0], &id, sizeof id) == sizeof id)
    acknowledged.push_back(id);
  ::kill(child, SIGKILL);
  int status = 0;
  ::waitpid(child, &status, 0);
  ::close(pipe_fd[0]);
  ASSERT_TRUE(WIFSIGNALED(status));
  ASSERT_EQ(acknowledged.size(), 60u);

  const SqliteTimeline t(db());
  const auto events = t.after(0, 100000);
  ASSERT_GE(events.size(), acknowledged.size());
  for (std::size_t i = 0; i < acknowledged.size(); ++i) {
    EXPECT_EQ(events[i].id, acknowledged[i]);
    EXPECT_EQ(events[i].t_ns, static_cast<std::int64_t>(i));
    EXPECT_EQ(events[i].state, dim(static_cast<double>(i)));
  }
}

// Another process holding the database's lock past the busy timeout fails the commit and the
// events staged with it; the timeline reopens and the next commit, once the lock is gone,
// stores events again (no restart). failing() tells it, without waiting for the lock.
TEST_F(TimelineTest, AFailedCommitFailsItsEventsAndTheTimelineRecoversByItself) {
  using namespace std::chrono_literals;
  TimelineOptions options;
  options.busy_timeout = 300ms;
  SqliteTimeline t(db(), options);
  t.append(1, "http", dim(0.1));
  EXPECT_FALSE(t.failing());
  {
    test::SqliteLock lock(db());
    const std::uint64_t a = t.stage(2, "http", dim(0.2), t.failures());
    const std::uint64_t b = t.stage(3, "http", dim(0.3), t.failures());
    EXPECT_THROW(t.commit(b), TimelineError);
    EXPECT_THROW(t.commit(a), TimelineError);  // in the same failed transaction
    EXPECT_EQ(t.failures(), 1u);
    const auto t0 = std::chrono::steady_clock::now();
    EXPECT_TRUE(t.failing());
    EXPECT_LT(std::chrono::steady_clock::now() - t0, 150ms);  // did not wait out the lock
    EXPECT_NE(t.last_error().find("locked"), std::string::npos) << t.last_error();
    // Validated before the failure: refused, since it may build on the events that failed.
    EXPECT_THROW(t.stage(4, "http", dim(0.4), 0), TimelineError);
    EXPECT_EQ(t.size(), 1u);  // readers still read
  }
  EXPECT_FALSE(t.failing());  // the lock is gone: writable again
  const TimelineEvent e = t.append(5, "http", dim(0.5));
  EXPECT_EQ(e.id, 2);
  const auto stored = t.after(0, 10);
  ASSERT_EQ(stored.size(), 2u);
  EXPECT_EQ(stored[1].t_ns, 5);
  EXPECT_EQ(stored[1].state, dim(0.5));
  // Still failing after a second failure, until a commit (or the check) succeeds.
  {
    test::SqliteLock lock(db());
    EXPECT_THROW(t.append(6, "http", dim(0.6)), TimelineError);
    EXPECT_EQ(t.failures(), 2u);
    EXPECT_TRUE(t.failing());
  }
  EXPECT_EQ(t.append(7, "http", dim(0.7)).id, 3);
  EXPECT_FALSE(t.failing());
}

TEST_F(TimelineTest, RefusesFilesThatAreNotATimelineAndLeavesThemAlone) {
  const auto junk = dir_ / "notes.txt";
  {
    std::ofstream f(junk);
    f << "not a database, just some text that is long enough to have a header............\n";
  }
  const auto size = std::filesystem::file_size(junk);
  try {
    const SqliteTimeline t(junk);
    ADD_FAILURE() << "opened a text file";
  } catch (const TimelineError& e) {
    EXPECT_NE(std::string(e.what()).find("notes.txt"), std::string::npos) << e.what();
  }
  EXPECT_EQ(std::filesystem::file_size(junk), size);
  EXPECT_THROW(SqliteTimeline(dir_ / "missing-dir" / "t.sqlite"), TimelineError);
}

}  // namespace
}  // namespace tilf::server
