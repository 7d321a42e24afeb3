#include "editing/libav_util.h"

#include <cstdarg>
#include <cstdio>
#include <filesystem>
#include <mutex>

extern "C" {
#include <libavutil/error.h>
#include <libavutil/log.h>
}

namespace nrt::libav {
namespace {

std::mutex& LogMutex() {
  static std::mutex mutex;
  return mutex;
}

std::string& LastLogError() {
  static std::string message;
  return message;
}

void LogCallback(void* /*avcl*/, int level, const char* fmt, va_list args) {
  if (level > AV_LOG_ERROR) return;
  char line[512];
  std::vsnprintf(line, sizeof(line), fmt, args);
  std::string message(line);
  while (!message.empty() && (message.back() == '\n' || message.back() == ' ')) message.pop_back();
  if (message.empty()) return;
  std::lock_guard<std::mutex> lock(LogMutex());
  LastLogError() = message;
}

}  // namespace

void InitLogging() {
  static std::once_flag once;
  std::call_once(once, [] { av_log_set_callback(LogCallback); });
}

std::string ErrorString(int errnum) {
  char buf[AV_ERROR_MAX_STRING_SIZE] = {};
  av_strerror(errnum, buf, sizeof(buf));
  std::string result(buf);
  std::lock_guard<std::mutex> lock(LogMutex());
  if (!LastLogError().empty()) {
    result += ": " + LastLogError();
    LastLogError().clear();
  }
  return result;
}

StatusOr<InputContextPtr> OpenInput(const std::string& path) {
  InitLogging();
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) return NotFound(path + ": no such file");
  if (std::filesystem::is_directory(path, ec)) return InvalidArgument(path + ": is a directory");
  {
    std::lock_guard<std::mutex> lock(LogMutex());
    LastLogError().clear();
  }
  AVFormatContext* raw = nullptr;
  int err = avformat_open_input(&raw, path.c_str(), nullptr, nullptr);
  if (err < 0) return CorruptData(path + ": not a media file (" + ErrorString(err) + ")");
  InputContextPtr ctx(raw);
  err = avformat_find_stream_info(ctx.get(), nullptr);
  if (err < 0) return CorruptData(path + ": cannot read stream info (" + ErrorString(err) + ")");
  return ctx;
}

}  // namespace nrt::libav
