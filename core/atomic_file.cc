#include "core/atomic_file.h"

#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

namespace nrt {
namespace {

namespace fs = std::filesystem;

std::string MakeTempPath(const std::string& final_path) {
  static std::atomic<int> counter{0};
  const fs::path p(final_path);
  const std::string ext = p.extension().string();
  // Appended piece by piece: GCC 12 warns falsely (-Wrestrict) on "." + std::string&&.
  std::string name = ".";
  name += p.filename().string();
  name += '.';
  name += std::to_string(::getpid());
  name += '-';
  name += std::to_string(counter++);
  name += ".tmp";
  name += ext;
  return (p.parent_path() / name).string();
}

}  // namespace

PendingFile::PendingFile(std::string final_path)
    : final_path_(std::move(final_path)), temp_path_(MakeTempPath(final_path_)) {}

PendingFile::~PendingFile() { Discard(); }

PendingFile::PendingFile(PendingFile&& other) noexcept
    : final_path_(std::move(other.final_path_)),
      temp_path_(std::move(other.temp_path_)),
      committed_(other.committed_) {
  other.committed_ = true;  // The moved-from object owns nothing.
}

PendingFile& PendingFile::operator=(PendingFile&& other) noexcept {
  if (this != &other) {
    Discard();
    final_path_ = std::move(other.final_path_);
    temp_path_ = std::move(other.temp_path_);
    committed_ = other.committed_;
    other.committed_ = true;
  }
  return *this;
}

Status PendingFile::Commit() {
  if (committed_) return Internal(final_path_ + ": output committed twice");
  if (std::rename(temp_path_.c_str(), final_path_.c_str()) != 0) {
    const std::string why = std::strerror(errno);
    Discard();
    return IoError(final_path_ + ": cannot finish writing (" + why + ")");
  }
  committed_ = true;
  return Status::Ok();
}

void PendingFile::Discard() {
  if (committed_ || temp_path_.empty()) return;
  std::error_code ec;
  fs::remove(temp_path_, ec);
}

Status CheckWritableOutput(const std::string& path) {
  if (path.empty()) return InvalidArgument("output path is empty");
  fs::path dir = fs::path(path).parent_path();
  if (dir.empty()) dir = ".";
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) {
    return NotFound(path + ": directory " + dir.string() + " does not exist");
  }
  if (fs::is_directory(path, ec)) return InvalidArgument(path + ": is a directory");
  if (::access(dir.c_str(), W_OK) != 0) {
    return IoError(path + ": directory " + dir.string() + " is not writable");
  }
  return Status::Ok();
}

Status WriteFileAtomically(const std::string& path, const std::string& contents) {
  NRT_RETURN_IF_ERROR(CheckWritableOutput(path));
  PendingFile pending(path);
  {
    std::ofstream out(pending.temp_path(), std::ios::binary | std::ios::trunc);
    if (!out) return IoError(path + ": cannot open for writing (" + std::strerror(errno) + ")");
    out.write(contents.data(), static_cast<std::streamsize>(contents.size()));
    out.flush();
    if (!out) return IoError(path + ": write failed (" + std::strerror(errno) + ")");
  }
  return pending.Commit();
}

StatusOr<std::string> ReadWholeFile(const std::string& path) {
  std::error_code ec;
  if (!fs::exists(path, ec)) return NotFound(path + ": no such file");
  if (fs::is_directory(path, ec)) return InvalidArgument(path + ": is a directory, not a file");
  std::ifstream in(path, std::ios::binary);
  if (!in) return IoError(path + ": cannot open (" + std::strerror(errno) + ")");
  std::ostringstream ss;
  ss << in.rdbuf();
  if (in.bad()) return IoError(path + ": read failed");
  return ss.str();
}

}  // namespace nrt
