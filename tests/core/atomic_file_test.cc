#include "core/atomic_file.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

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
