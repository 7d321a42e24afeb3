#include "core/atomic_file.h"

#include <gtest/gtest.h>

#include <signal.h>

#include <filesystem>
#include <fstream>
#include <memory>
#include <vector>

namespace nrt {
namespace {

namespace fs = std::filesystem;

class AtomicFileTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("nrt_atomic_" + std::to_string(::testing::UnitTest::GetInstance()->random_seed()) +
            "_" + ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  int CountEntries() const {
    int n = 0;
    for ([[maybe_unused]] const auto& e : fs::directory_iterator(dir_)) ++n;
    return n;
  }
  fs::path dir_;
};

TEST_F(AtomicFileTest, WritesAndReadsBack) {
  const std::string path = (dir_ / "a.txt").string();
  ASSERT_TRUE(WriteFileAtomically(path, "hello").ok());
  auto text = ReadWholeFile(path);
  ASSERT_TRUE(text.ok());
  EXPECT_EQ(*text, "hello");
  EXPECT_EQ(CountEntries(), 1);  // No temporary left.
}

TEST_F(AtomicFileTest, UncommittedOutputLeavesExistingFileIntact) {
  const std::string path = (dir_ / "b.txt").string();
  ASSERT_TRUE(WriteFileAtomically(path, "old").ok());
  {
    PendingFile pending(path);
    std::ofstream(pending.temp_path()) << "half-written";
    EXPECT_EQ(fs::path(pending.temp_path()).extension(), ".txt");
  }  // Destroyed without Commit().
  EXPECT_EQ(*ReadWholeFile(path), "old");
  EXPECT_EQ(CountEntries(), 1);
}

// A run stopped by a signal removes its temporaries, more of them than one chunk of the
// handler's list holds (an EXR sequence's frames), and leaves existing and committed files as
// they were; the signal still ends the process.
void WriteThenSignal(const fs::path& dir, int sig) {
  RemoveTemporariesOnSignals();
  PendingFile done((dir / "done.txt").string());
  std::ofstream(done.temp_path()) << "done";
  if (!done.Commit().ok()) return;
  std::vector<std::unique_ptr<PendingFile>> pending;
  for (int k = 0; k < 150; ++k) {
    pending.push_back(std::make_unique<PendingFile>((dir / ("frame." + std::to_string(k) + ".exr")).string()));
    std::ofstream(pending.back()->temp_path()) << "partial";
  }
  pending.push_back(std::make_unique<PendingFile>((dir / "old.txt").string()));
  std::ofstream(pending.back()->temp_path()) << "new, half-written";
  pending.erase(pending.begin() + 10);  // A slot freed and reused is still removed.
  pending.push_back(std::make_unique<PendingFile>((dir / "late.txt").string()));
  std::ofstream(pending.back()->temp_path()) << "late";
  ::raise(sig);
}

TEST_F(AtomicFileTest, SignalRemovesTemporariesAndKeepsFinishedFiles) {
  for (int sig : {SIGTERM, SIGINT}) {
    ASSERT_TRUE(WriteFileAtomically((dir_ / "old.txt").string(), "old").ok());
    EXPECT_EXIT(WriteThenSignal(dir_, sig), ::testing::KilledBySignal(sig), "");
    EXPECT_EQ(*ReadWholeFile((dir_ / "old.txt").string()), "old");
    EXPECT_EQ(*ReadWholeFile((dir_ / "done.txt").string()), "done");
    EXPECT_EQ(CountEntries(), 2) << "signal " << sig;  // old.txt and done.txt, no temporaries.
    fs::remove(dir_ / "done.txt");
  }
}

TEST_F(AtomicFileTest, MissingDirectoryIsAnErrorNamingIt) {
  const std::string path = (dir_ / "nope" / "c.txt").string();
  const Status s = WriteFileAtomically(path, "x");
  EXPECT_EQ(s.code(), StatusCode::kNotFound);
  EXPECT_NE(s.message().find("does not exist"), std::string::npos);
  EXPECT_NE(s.message().find("c.txt"), std::string::npos);
}

TEST_F(AtomicFileTest, MissingFileIsNotFound) {
  auto r = ReadWholeFile((dir_ / "missing.json").string());
  EXPECT_EQ(r.status().code(), StatusCode::kNotFound);
  EXPECT_NE(r.status().message().find("missing.json"), std::string::npos);
}

}  // namespace
}  // namespace nrt
