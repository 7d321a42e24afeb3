// nrt-replace and nrt-superimpose end to end on a small nrt-synth shot (160x96, 8 frames, exact
// lattice): EXR layers, the ST-map convention against OpenImageIO's st_warp, the text matte
// against nrt-synth's text mask, and the error paths (clear message, exit code, nothing left).
#include <gtest/gtest.h>

#include <OpenImageIO/imagebuf.h>
#include <OpenImageIO/imagebufalgo.h>
#include <OpenImageIO/imageio.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "core/color.h"
#include "core/lattice_io.h"
#include "editing/media.h"
#include "tests/editing/edit_metrics.h"
#include "tests/editing/media_test_util.h"

namespace nrt {
namespace {

namespace fs = std::filesystem;

std::string Tool(const std::string& name) { return std::string(NRT_TOOLS_DIR) + "/" + name; }

// Exit status of a shell command (stdout/stderr to `log` when given).
int Shell(const std::string& command, const std::string& log = "/dev/null") {
  const int rc = std::system((command + " > " + log + " 2>&1").c_str());
  return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
}

// One named EXR channel as CV_32FC1 (empty if missing).
cv::Mat ExrChannel(const std::string& path, const std::string& name) {
  OIIO::ImageBuf buf(path);
  if (!buf.read(0, 0, true, OIIO::TypeDesc::FLOAT)) return cv::Mat();
  const int c = buf.spec().channelindex(name);
  if (c < 0) return cv::Mat();
  cv::Mat out(buf.spec().height, buf.spec().width, CV_32FC1);
  buf.get_pixels(OIIO::ROI(0, out.cols, 0, out.rows, 0, 1, c, c + 1), OIIO::TypeDesc::FLOAT, out.data);
  return out;
}

class EditingTools : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new testing::TempDir();
    texture_ = dir_->File("texture.png");
    constexpr int n = 32;  // Minified about 2x on 16 px textons: the filters matter.
    cv::Mat tex(n, n, CV_32FC3);
    for (int y = 0; y < n; ++y) {
      for (int x = 0; x < n; ++x) {
        cv::Vec3f c(0.2f + 0.7f * x / (n - 1.0f), 0.3f + 0.5f * y / (n - 1.0f), 0.6f);
        if ((x * 32 / n >= 4 && x * 32 / n < 12) || (y * 32 / n >= 20 && y * 32 / n < 26)) c *= 0.3f;
        tex.at<cv::Vec3f>(y, x) = c;
      }
    }
    ASSERT_TRUE(WriteImage(texture_, tex).ok());
    shot_ = dir_->File("shot");
    ASSERT_EQ(Shell(Tool("nrt-synth") + " --scene cloth --size 160x96 --frames 8 --texton-px 16 "
                    "--text AB --text-at -1,-1 --text-height 2 -q -o " + shot_),
              0);
  }
  static void TearDownTestSuite() {
    delete dir_;
    dir_ = nullptr;
  }
  static std::string Video() { return shot_ + "/video.mp4"; }
  static std::string Gt() { return shot_ + "/gt.json"; }
  // nrt-replace on the shot with its ground-truth lattice and the texture; outputs to add.
  static std::string ReplaceShot() {
    return Tool("nrt-replace") + " " + Video() + " --lattice " + Gt() + " --texture " + texture_;
  }

  static testing::TempDir* dir_;
  static std::string texture_;
  static std::string shot_;
};
testing::TempDir* EditingTools::dir_ = nullptr;
std::string EditingTools::texture_;
std::string EditingTools::shot_;

TEST_F(EditingTools, ReplaceWritesMp4AndExrLayers) {
  testing::TempDir out;
  fs::create_directories(out.path() / "exr");
  ASSERT_EQ(Shell(ReplaceShot() + " -q -o " + out.File("out.mp4") + " --exr " + out.File("exr/out.####.exr")), 0);
  const auto frames = testing::ReadAllFrames(out.File("out.mp4"));
  EXPECT_EQ(frames.size(), 8u);
  const std::string exr = out.File("exr/out.0003.exr");
  auto input = OIIO::ImageInput::open(exr);
  ASSERT_TRUE(input) << exr;
  const OIIO::ImageSpec spec = input->spec();
  EXPECT_EQ(spec.width, 160);
  EXPECT_EQ(spec.height, 96);
  for (const char* name : {"R", "G", "B", "A", "st.u", "st.v", "shading.R", "matte.A"}) {
    EXPECT_GE(spec.channelindex(name), 0) << name;
  }
  // ST coordinates are data: 32-bit float; colour is half.
  EXPECT_EQ(spec.channelformat(spec.channelindex("st.u")), OIIO::TypeDesc::FLOAT);
  EXPECT_EQ(spec.channelformat(spec.channelindex("R")), OIIO::TypeDesc::HALF);
  EXPECT_EQ(spec.get_string_attribute("compression"), "zip");
  // The EXR composite is the linear version of the MP4 frame, to coding error: 4:2:0 chroma
  // subsampling of a sharp colour texture at 16 px per texton costs about 28 dB here.
  cv::Mat rgb;
  cv::merge(std::vector<cv::Mat>{ExrChannel(exr, "R"), ExrChannel(exr, "G"), ExrChannel(exr, "B")}, rgb);
  EXPECT_GT(testing::Psnr(LinearToSrgb(rgb), frames[3]), 25.0);
}

// A texture's alpha is kept: where it is transparent the surface shows as it was. Its right
// half transparent (one copy per texton), the insert's matte covers half of what the opaque
// texture's does, to the edge pixels' share.
TEST_F(EditingTools, TextureAlphaLeavesTheSurfaceWhereTransparent) {
  testing::TempDir out;
  constexpr int n = 32;
  cv::Mat rgba(n, n, CV_32FC4, cv::Scalar(0.8, 0.3, 0.2, 1.0));
  rgba(cv::Rect(n / 2, 0, n / 2, n)).setTo(cv::Scalar(0.1, 0.9, 0.1, 0.0));
  const std::string half = out.File("half.png");
  ASSERT_TRUE(WriteImage(half, rgba).ok());
  double matte_sum[2] = {0, 0};
  const std::string textures[2] = {texture_, half};
  for (int k = 0; k < 2; ++k) {
    const std::string dir = out.File("exr" + std::to_string(k));
    fs::create_directories(dir);
    ASSERT_EQ(Shell(Tool("nrt-replace") + " " + Video() + " --lattice " + Gt() + " --texture " + textures[k] +
                    " -q -o " + out.File("out" + std::to_string(k) + ".mp4") + " --exr " + dir + "/out.####.exr"),
              0);
    matte_sum[k] = cv::sum(ExrChannel(dir + "/out.0003.exr", "matte.A"))[0];
  }
  ASSERT_GT(matte_sum[0], 1000.0);
  EXPECT_NEAR(matte_sum[1] / matte_sum[0], 0.5, 0.05);
}

// A farm chunk: --frames renders part of the shot to EXR alone (no -o), numbered from
// --start-number, with the same pixels in every channel as a run over the whole shot (its
// lighting windows and reference texton are those of the whole shot).
TEST_F(EditingTools, FrameChunkMatchesTheWholeShot) {
  testing::TempDir out;
  for (const char* dir : {"whole", "chunk"}) fs::create_directories(out.path() / dir);
  const std::string common = ReplaceShot() + " -q --start-number 1001 --exr ";
  ASSERT_EQ(Shell(common + out.File("whole/o.####.exr") + " -o " + out.File("whole.mp4")), 0);
  ASSERT_EQ(Shell(common + out.File("chunk/o.####.exr") + " --frames 1004-1005,1008"), 0);
  std::vector<std::string> written;
  for (const auto& e : fs::directory_iterator(out.path() / "chunk")) written.push_back(e.path().filename().string());
  std::sort(written.begin(), written.end());
  EXPECT_EQ(written, (std::vector<std::string>{"o.1004.exr", "o.1005.exr", "o.1008.exr"}));
  for (const std::string& name : written) {
    for (const char* channel : {"R", "G", "B", "matte.A", "shading.R", "st.u", "st.v"}) {
      const cv::Mat whole = ExrChannel(out.File("whole/" + name), channel);
      const cv::Mat chunk = ExrChannel(out.File("chunk/" + name), channel);
      ASSERT_EQ(whole.size(), chunk.size());
      EXPECT_EQ(cv::norm(whole, chunk, cv::NORM_INF), 0.0) << name << " " << channel;
    }
  }
  // Frames past the shot: a usage error naming its range.
  const std::string log = out.File("log.txt");
  EXPECT_EQ(Shell(common + out.File("chunk/o.####.exr") + " --frames 1007-1020", log), 2);
  EXPECT_NE(testing::Capture("cat " + log).find("1001-1008"), std::string::npos);
}

// Resuming a farm job: --skip-existing renders the frames whose EXR is missing (each committed
// as it is done) and leaves the others; the sequence then matches a run over the whole shot,
// and a run with nothing missing does nothing.
TEST_F(EditingTools, SkipExistingResumesTheSequence) {
  testing::TempDir out;
  for (const char* dir : {"whole", "resumed"}) fs::create_directories(out.path() / dir);
  const std::string common = ReplaceShot() + " -q --exr ";
  ASSERT_EQ(Shell(common + out.File("whole/o.####.exr")), 0);
  // An earlier run that stopped after frames 0-2 and 5.
  for (const char* done : {"o.0000.exr", "o.0001.exr", "o.0002.exr", "o.0005.exr"}) {
    fs::copy_file(out.File(std::string("whole/") + done), out.File(std::string("resumed/") + done));
  }
  const auto stamp = fs::last_write_time(out.File("resumed/o.0005.exr"));
  ASSERT_EQ(Shell(common + out.File("resumed/o.####.exr") + " --skip-existing"), 0);
  EXPECT_EQ(fs::last_write_time(out.File("resumed/o.0005.exr")), stamp);  // Left alone.
  for (int k = 0; k < 8; ++k) {
    char name[32];
    std::snprintf(name, sizeof(name), "o.%04d.exr", k);
    ASSERT_TRUE(fs::exists(out.File(std::string("resumed/") + name))) << name;
    EXPECT_EQ(cv::norm(ExrChannel(out.File(std::string("whole/") + name), "R"),
                       ExrChannel(out.File(std::string("resumed/") + name), "R"), cv::NORM_INF),
              0.0)
        << name;
  }
  const std::string log = out.File("log.txt");
  EXPECT_EQ(Shell(ReplaceShot() + " --exr " + out.File("resumed/o.####.exr") + " --skip-existing", log), 0);
  EXPECT_NE(testing::Capture("cat " + log).find("all 8 frames"), std::string::npos);
  // With an MP4 it would be no resumed video: a usage error.
  EXPECT_EQ(Shell(common + out.File("resumed/o.####.exr") + " --skip-existing -o " + out.File("x.mp4")), 2);
}

// Frame times of a video, as ffprobe reads them.
std::string FrameTimes(const std::string& video) {
  return testing::Capture("ffprobe -v error -select_streams v:0 -show_entries frame=pts_time -of csv=p=0 " + video +
                          " | cut -d, -f1 | grep .");
}

// A variable frame rate (phone footage; here a gap of half a second after frame 4) keeps its
// frame times through nrt-replace, so the picture stays in sync with the source's audio, an
// anamorphic source keeps its pixel shape (players would show it squeezed otherwise), and the
// start timecode is kept for the conform.
TEST_F(EditingTools, SourceTimingAndPixelShapeAreKept) {
  testing::TempDir out;
  const std::string vfr = out.File("vfr.mp4");
  ASSERT_TRUE(testing::Ffmpeg("-i " + Video() + " -vf \"setpts='(N/30+gte(N\\,4)*0.5)/TB',setsar=4/3\" " +
                              "-fps_mode vfr -c:v libx264 -crf 10 -timecode 01:00:10:05 " + vfr));
  const std::string source_times = FrameTimes(vfr);
  ASSERT_NE(source_times.find("0.633333"), std::string::npos) << source_times;  // Frame 4: 4/30 + 0.5.
  ASSERT_EQ(Shell(Tool("nrt-replace") + " " + vfr + " --lattice " + Gt() + " --texture " + texture_ + " -q -o " +
                  out.File("out.mp4")),
            0);
  EXPECT_EQ(FrameTimes(out.File("out.mp4")), source_times);
  EXPECT_EQ(testing::Capture("ffprobe -v error -select_streams v:0 -show_entries stream=sample_aspect_ratio "
                             "-of csv=p=0 " + out.File("out.mp4")),
            "4:3");
  EXPECT_EQ(testing::Capture("ffprobe -v error -select_streams v:0 -show_entries stream_tags=timecode "
                             "-of csv=p=0 " + out.File("out.mp4")),
            "01:00:10:05");
}

// Each EXR frame carries the source's rate and pixel shape and its own timecode, counted from
// the source's start timecode by the frame's place in the shot: frames of a chunk rendered on
// its own conform as the whole shot's would.
TEST_F(EditingTools, ExrFramesCarryRatePixelShapeAndTheirTimecode) {
  testing::TempDir out;
  const std::string source = out.File("tc.mp4");
  ASSERT_TRUE(testing::Ffmpeg("-i " + Video() + " -vf setsar=4/3 -c:v libx264 -crf 10 -timecode 01:00:10:05 " +
                              source));
  fs::create_directories(out.path() / "exr");
  ASSERT_EQ(Shell(Tool("nrt-replace") + " " + source + " --lattice " + Gt() + " --texture " + texture_ +
                  " -q --frames 3-5 --exr " + out.File("exr/o.####.exr")),
            0);
  for (int k = 3; k <= 5; ++k) {
    char name[32];
    std::snprintf(name, sizeof(name), "exr/o.%04d.exr", k);
    auto input = OIIO::ImageInput::open(out.File(name));
    ASSERT_TRUE(input) << name;
    const OIIO::ImageSpec& spec = input->spec();
    const OIIO::ParamValue* tc = spec.find_attribute("smpte:TimeCode", OIIO::TypeTimeCode);
    ASSERT_NE(tc, nullptr) << name;
    char expected[16];
    std::snprintf(expected, sizeof(expected), "01:00:10:%02d", 5 + k);
    EXPECT_EQ(tc->get_string(), expected) << name;
    const OIIO::ParamValue* rate = spec.find_attribute("framesPerSecond", OIIO::TypeRational);
    ASSERT_NE(rate, nullptr) << name;
    EXPECT_EQ(rate->get_string(), "30/1") << name;
    EXPECT_NEAR(spec.get_float_attribute("PixelAspectRatio"), 4.0f / 3.0f, 1e-6f) << name;
  }
}

// An odd-sized source (which 4:2:0 cannot hold) keeps its size in every output: the MP4 as
// 4:4:4 and the EXRs, nothing cropped, and the MP4 is the EXR composite to coding error.
TEST_F(EditingTools, OddSizedSourceKeepsItsSize) {
  testing::TempDir out;
  const std::string odd = out.File("odd.mp4");
  ASSERT_TRUE(testing::Ffmpeg("-i " + Video() + " -vf format=yuv444p,crop=159:95:0:0 -c:v libx264 -crf 10 " + odd));
  fs::create_directories(out.path() / "exr");
  ASSERT_EQ(Shell(Tool("nrt-replace") + " " + odd + " --texton \"$(cat " + shot_ + "/init.txt)\" --texture " +
                  texture_ + " -q -o " + out.File("out.mp4") + " --exr " + out.File("exr/out.####.exr")),
            0);
  const auto frames = testing::ReadAllFrames(out.File("out.mp4"));
  ASSERT_EQ(frames.size(), 8u);
  EXPECT_EQ(frames[3].cols, 159);
  EXPECT_EQ(frames[3].rows, 95);
  const std::string exr = out.File("exr/out.0003.exr");
  cv::Mat rgb;
  cv::merge(std::vector<cv::Mat>{ExrChannel(exr, "R"), ExrChannel(exr, "G"), ExrChannel(exr, "B")}, rgb);
  ASSERT_EQ(rgb.size(), cv::Size(159, 95));
  // Measured 31.2 dB (full-resolution chroma; the 4:2:0 case above is about 28): the floor is
  // the 4:2:0 case's, so a frame shifted or scaled by the odd size would fail it by far.
  EXPECT_GT(testing::Psnr(LinearToSrgb(rgb), frames[3]), 25.0);
}

// The ST map into the texture, warped by OpenImageIO's st_warp, reproduces the unlit composite.
// We write Nuke's convention (normalised, origin bottom-left, pixel centres at (x + 0.5) / W);
// OIIO 2.4's st_warp takes a top-left origin unless flip_t is set. Its Gaussian filter is the
// closest to our trilinear mip-mapping (a triangle filter agrees to 80+ dB where the texture is
// magnified, which pins the geometry; minified, filter shapes differ at sharp edges).
TEST_F(EditingTools, StMapReproducesGeometryWithOiioStWarp) {
  testing::TempDir out;
  fs::create_directories(out.path() / "exr");
  ASSERT_EQ(Shell(ReplaceShot() + " --no-lighting --no-occluders -q -o " + out.File("out.mp4") + " --exr " +
                  out.File("exr/out.####.exr")),
            0);
  const std::string exr = out.File("exr/out.0004.exr");
  auto tex = ReadImageLinear(texture_);
  ASSERT_TRUE(tex.ok());
  OIIO::ImageBuf src(OIIO::ImageSpec(tex->cols, tex->rows, 3, OIIO::TypeDesc::FLOAT), tex->data);
  OIIO::ImageBuf st(exr);
  ASSERT_TRUE(st.read(0, 0, true, OIIO::TypeDesc::FLOAT));
  const int cu = st.spec().channelindex("st.u"), cv_ = st.spec().channelindex("st.v");
  OIIO::ImageBuf warped = OIIO::ImageBufAlgo::st_warp(
      src, st, "gaussian", 0, cu, cv_, false, /*flip_t=*/true,
      OIIO::ROI(0, st.spec().width, 0, st.spec().height, 0, 1, 0, 3));
  ASSERT_FALSE(warped.has_error()) << warped.geterror();
  cv::Mat w(warped.spec().height, warped.spec().width, CV_32FC3);
  warped.get_pixels(OIIO::ROI(0, w.cols, 0, w.rows, 0, 1, 0, 3), OIIO::TypeDesc::FLOAT, w.data);
  cv::Mat comp;
  cv::merge(std::vector<cv::Mat>{ExrChannel(exr, "R"), ExrChannel(exr, "G"), ExrChannel(exr, "B")}, comp);
  const cv::Mat matte = ExrChannel(exr, "matte.A");
  // Interior pixels of the pattern, 2 px away from the texture's wrap seams, where st_warp's
  // derivative-sized filter spans the jump from 1 to 0 (a compositor tiles with a wrap mode).
  const cv::Mat su = ExrChannel(exr, "st.u"), sv = ExrChannel(exr, "st.v");
  double sse = 0, n = 0;
  constexpr int kSeamPx = 2;
  for (int y = kSeamPx; y < w.rows - kSeamPx; ++y) {
    for (int x = kSeamPx; x < w.cols - kSeamPx; ++x) {
      if (matte.at<float>(y, x) < 0.999f) continue;
      bool seam = false;
      for (int dy = -kSeamPx; dy <= kSeamPx; ++dy) {
        for (int dx = -kSeamPx; dx <= kSeamPx; ++dx) {
          seam |= std::abs(su.at<float>(y + dy, x + dx) - su.at<float>(y, x)) > 0.5f ||
                  std::abs(sv.at<float>(y + dy, x + dx) - sv.at<float>(y, x)) > 0.5f ||
                  matte.at<float>(y + dy, x + dx) < 0.999f;
        }
      }
      if (seam) continue;
      const cv::Vec3f d = LinearToSrgb(w)(cv::Rect(x, y, 1, 1)).at<cv::Vec3f>(0, 0) -
                          LinearToSrgb(comp)(cv::Rect(x, y, 1, 1)).at<cv::Vec3f>(0, 0);
      sse += d.dot(d);
      n += 3;
    }
  }
  ASSERT_GT(n, 3 * 300);
  const double psnr = testing::PsnrFromMse(sse / n);
  std::printf("st_warp vs unlit composite: %.2f dB over %.0f pixels\n", psnr, n / 3);
  EXPECT_GE(psnr, 35.0);
}

TEST_F(EditingTools, SuperimposedTextMatchesGroundTruthMask) {
  testing::TempDir out;
  fs::create_directories(out.path() / "exr");
  ASSERT_EQ(Shell(Tool("nrt-superimpose") + " " + Video() + " --lattice " + Gt() +
                  " --text AB --at -1,-1 --height 2 -q -o " + out.File("out.mp4") + " --exr " +
                  out.File("exr/out.####.exr")),
            0);
  std::vector<cv::Mat> ours, truth;
  for (int f = 0; f < 8; ++f) {
    ours.push_back(ExrChannel(ExpandFramePattern(out.File("exr/out.####.exr"), f), "matte.A"));
    auto mask = ReadImage(ExpandFramePattern(shot_ + "/text_mask/mask.%04d.png", f));
    ASSERT_TRUE(mask.ok());
    std::vector<cv::Mat> ch;
    cv::split(mask->pixels, ch);
    truth.push_back(ch[0]);
    ASSERT_FALSE(ours.back().empty());
  }
  const double iou = testing::MaskIou(ours, truth);
  std::printf("text matte IoU %.3f\n", iou);
  EXPECT_GE(iou, 0.9);
}

// Every failure: exit 1 (2 for usage), one line naming the problem, no output left behind.
class EditingToolErrors : public EditingTools {
 protected:
  void ExpectFailure(const std::string& args, int code, const std::string& needle) {
    testing::TempDir out;
    const std::string log = out.File("log.txt");
    EXPECT_EQ(Shell(args + " -o " + out.File("out.mp4") + " --exr " + out.File("out.####.exr"), log),
              code)
        << args;
    const std::string message = testing::Capture("cat " + log);
    EXPECT_NE(message.find(needle), std::string::npos) << message;
    std::vector<std::string> left;
    for (const auto& e : fs::directory_iterator(out.path())) {
      if (e.path().filename() != "log.txt") left.push_back(e.path().filename().string());
    }
    EXPECT_TRUE(left.empty()) << args << " left " << (left.empty() ? "" : left[0]);
  }
};

TEST_F(EditingToolErrors, MissingTexture) {
  ExpectFailure(Tool("nrt-replace") + " " + Video() + " --lattice " + Gt() + " --texture /nonexistent/t.png",
                1, "/nonexistent/t.png");
}

TEST_F(EditingToolErrors, UnreadableTexture) {
  testing::TempDir d;
  const std::string bad = d.File("bad.png");
  std::FILE* f = std::fopen(bad.c_str(), "w");
  std::fputs("not a png", f);
  std::fclose(f);
  ExpectFailure(Tool("nrt-replace") + " " + Video() + " --lattice " + Gt() + " --texture " + bad, 1, "bad.png");
}

TEST_F(EditingToolErrors, LatticeFromAnotherVideoSize) {
  testing::TempDir d;
  ASSERT_EQ(Shell(Tool("nrt-synth") + " --scene cloth --size 128x64 --frames 2 --texton-px 16 -q -o " +
                  d.File("other")),
            0);
  ExpectFailure(Tool("nrt-replace") + " " + Video() + " --lattice " + d.File("other/gt.json") +
                    " --texture " + texture_,
                1, "128x64");
}

TEST_F(EditingToolErrors, TextWithNoGlyphs) {
  ExpectFailure(Tool("nrt-superimpose") + " " + Video() + " --lattice " + Gt() + " --text '   '", 1,
                "no glyphs");
}

TEST_F(EditingToolErrors, UnwritableOutputDirectory) {
  testing::TempDir d;
  const std::string log = d.File("log.txt");
  EXPECT_EQ(Shell(ReplaceShot() + " -o /nonexistent-dir/out.mp4", log), 1);
  EXPECT_NE(testing::Capture("cat " + log).find("/nonexistent-dir"), std::string::npos);
  EXPECT_FALSE(fs::exists("/nonexistent-dir"));
}

// An EXR path without a frame-number pattern would take every frame of a shot in turn.
TEST_F(EditingToolErrors, ExrPathWithoutFramePattern) {
  testing::TempDir out;
  const std::string log = out.File("log.txt");
  EXPECT_EQ(Shell(ReplaceShot() + " -o " + out.File("out.mp4") + " --exr " + out.File("single.exr"), log), 2);
  EXPECT_NE(testing::Capture("cat " + log).find("single.exr"), std::string::npos);
  EXPECT_FALSE(fs::exists(out.File("single.exr")));
  EXPECT_FALSE(fs::exists(out.File("out.mp4")));
}

TEST_F(EditingToolErrors, NeitherLatticeNorTexton) {
  ExpectFailure(Tool("nrt-replace") + " " + Video() + " --texture " + texture_, 2, "--lattice");
}

// More threads asked for than there are cores: the tool runs on the cores it has, with nothing
// on stderr about it (OpenCV's TBB backend warned once per process).
TEST_F(EditingTools, MoreThreadsThanCoresRunQuietly) {
  testing::TempDir d;
  const std::string out = d.File("track.json"), log = d.File("stderr.txt");
  ASSERT_EQ(Shell(Tool("nrt-track") + " " + Video() + " --lattice " + Gt() + " --threads 256 -q -o " + out, log), 0);
  std::ifstream in(log);
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_EQ(text, "");
  EXPECT_TRUE(fs::exists(out));
}

// nrt-track --lattice: tracks from a given first lattice (here the shot's exact one), keeping
// its textons where they are in the first frame.
TEST_F(EditingTools, TrackStartsFromALatticeFile) {
  testing::TempDir d;
  const std::string out = d.File("track.json");
  ASSERT_EQ(Shell(Tool("nrt-track") + " " + Video() + " --lattice " + Gt() + " -q -o " + out), 0);
  auto tracked = ReadLatticeFile(out);
  auto gt = ReadLatticeFile(Gt());
  ASSERT_TRUE(tracked.ok() && gt.ok());
  ASSERT_EQ(tracked->frames.size(), gt->frames.size());
  EXPECT_EQ(tracked->coupling, gt->coupling);  // The file's coupling, no preset or flag given.
  const Lattice& first = tracked->frames[0];
  int kept = 0;
  for (const Texton& t : gt->frames[0].textons) {
    const Texton* mine = first.Find(t.i, t.j);
    if (mine == nullptr) continue;
    ++kept;
    EXPECT_EQ(mine->quad, t.quad);
  }
  EXPECT_GT(kept, 0);
  // The exact start and a clean cloth shot: the last frame is tracked to sub-pixel accuracy.
  double sum = 0.0;
  int n = 0;
  for (const Texton& t : tracked->frames.back().textons) {
    const Texton* truth = gt->frames.back().Find(t.i, t.j);
    if (truth == nullptr || !t.Visible() || !truth->Visible()) continue;
    for (int k = 0; k < 4; ++k) sum += std::pow(cv::norm(t.quad[k] - truth->quad[k]), 2);
    n += 4;
  }
  ASSERT_GT(n, 0);
  EXPECT_LT(std::sqrt(sum / n), 0.5);
  // A preset's coupling wins over the file's: the crowd preset (loose, similarity shape pull).
  const std::string loose = d.File("loose.json");
  ASSERT_EQ(Shell(Tool("nrt-track") + " " + Video() + " --lattice " + Gt() + " --preset crowd -q -o " + loose), 0);
  auto loose_track = ReadLatticeFile(loose);
  ASSERT_TRUE(loose_track.ok());
  EXPECT_EQ(loose_track->coupling, Coupling::kLoose);
  EXPECT_EQ(loose_track->frames.size(), gt->frames.size());
}

TEST_F(EditingTools, TrackFromABadLatticeFileFailsWithOneLine) {
  testing::TempDir d;
  ASSERT_EQ(Shell(Tool("nrt-synth") + " --scene cloth --size 128x64 --frames 2 --texton-px 16 -q -o " +
                  d.File("other")),
            0);
  const std::string out = d.File("track.json");
  const std::string log = d.File("log.txt");
  auto expect_failure = [&](const std::string& args, int code, const std::string& needle) {
    EXPECT_EQ(Shell(Tool("nrt-track") + " " + Video() + " " + args + " -o " + out, log), code) << args;
    const std::string message = testing::Capture("cat " + log);
    EXPECT_NE(message.find(needle), std::string::npos) << message;
    EXPECT_FALSE(fs::exists(out)) << args;
  };
  expect_failure("--lattice " + Gt() + " --texton 1,1,20,1,1,20", 2, "--texton");
  expect_failure("", 2, "--lattice");
  expect_failure("--lattice " + Gt() + " --frame 500", 1, "no frame 500");
  expect_failure("--lattice " + d.File("other/gt.json"), 1, "128x64");
  expect_failure("--lattice " + d.File("missing.json"), 1, "missing.json");
  // A preset naming a channel the tracker does not know: bad usage, the choices listed.
  std::ofstream(d.File("bad_channel.json")) << R"({"channel": "chroma"})";
  expect_failure("--lattice " + Gt() + " --preset " + d.File("bad_channel.json"), 2,
                 "channel: expected luma, chromaticity");
}

}  // namespace
}  // namespace nrt
