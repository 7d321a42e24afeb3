#include <OpenImageIO/imageio.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <string>

#include "core/color.h"
#include "editing/media.h"
#include "media_test_util.h"

namespace nrt {
namespace {

using testing::TempDir;

cv::Mat Ramp(int width, int height) {
  cv::Mat rgb(height, width, CV_32FC3);
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      rgb.at<cv::Vec3f>(y, x) = cv::Vec3f(static_cast<float>(x) / (width - 1),
                                          static_cast<float>(y) / (height - 1),
                                          0.5f * static_cast<float>(x + y) / (width + height));
    }
  }
  return rgb;
}

double MaxAbsDiff(const cv::Mat& a, const cv::Mat& b) {
  double max_diff = 0.0;
  cv::minMaxLoc(cv::Mat(cv::abs(a - b)).reshape(1), nullptr, &max_diff);
  return max_diff;
}

TEST(ImageIo, PngRoundTripWithinHalfAnEightBitStep) {
  TempDir dir;
  const cv::Mat rgb = Ramp(40, 30);
  const std::string path = dir.File("ramp.png");
  ASSERT_TRUE(WriteImage(path, rgb).ok());
  auto image = ReadImage(path);
  ASSERT_TRUE(image.ok()) << image.status().message();
  EXPECT_EQ(image->transfer, Transfer::kSrgb);
  ASSERT_EQ(image->pixels.type(), CV_32FC3);
  EXPECT_LE(MaxAbsDiff(image->pixels, rgb), 0.5 / 255 + 1e-6);
}

TEST(ImageIo, SixteenBitPngKeepsFullPrecision) {
  TempDir dir;
  const cv::Mat rgb = Ramp(40, 30);
  const std::string path = dir.File("ramp16.png");
  WriteImageOptions options;
  options.bit_depth = 16;
  ASSERT_TRUE(WriteImage(path, rgb, options).ok());
  auto image = ReadImage(path);
  ASSERT_TRUE(image.ok());
  EXPECT_LE(MaxAbsDiff(image->pixels, rgb), 0.5 / 65535 + 1e-6);
}

TEST(ImageIo, ExrIsLinearHalf) {
  TempDir dir;
  cv::Mat rgb = Ramp(16, 8) * 4.0;  // Linear light may exceed 1.
  const std::string path = dir.File("lin.exr");
  ASSERT_TRUE(WriteImage(path, rgb).ok());
  auto image = ReadImage(path);
  ASSERT_TRUE(image.ok());
  EXPECT_EQ(image->transfer, Transfer::kLinear);
  // Half keeps 11 significant bits: relative error <= 2^-11 (values up to 4).
  EXPECT_LE(MaxAbsDiff(image->pixels, rgb), 4.0 / 2048);
  auto input = OIIO::ImageInput::open(path);
  ASSERT_TRUE(input);
  EXPECT_EQ(input->spec().format, OIIO::TypeDesc::HALF);
  EXPECT_EQ(input->spec().get_string_attribute("compression"), "zip");
}

TEST(ImageIo, TiffIsSixteenBitAndJpegIsClose) {
  TempDir dir;
  const cv::Mat rgb = Ramp(32, 32);
  ASSERT_TRUE(WriteImage(dir.File("a.tif"), rgb).ok());
  auto tif = ReadImage(dir.File("a.tif"));
  ASSERT_TRUE(tif.ok());
  EXPECT_LE(MaxAbsDiff(tif->pixels, rgb), 0.5 / 65535 + 1e-6);
  ASSERT_TRUE(WriteImage(dir.File("a.jpg"), rgb).ok());
  auto jpg = ReadImage(dir.File("a.jpg"));
  ASSERT_TRUE(jpg.ok());
  // Lossy at quality 95 on a smooth ramp: a few 8-bit steps.
  EXPECT_LE(MaxAbsDiff(jpg->pixels, rgb), 8.0 / 255);
}

TEST(ImageIo, GreyExpandsToRgbAndAlphaIsOptional) {
  TempDir dir;
  cv::Mat grey(8, 8, CV_32FC1, cv::Scalar(0.25));
  ASSERT_TRUE(WriteImage(dir.File("g.png"), grey).ok());
  auto g = ReadImage(dir.File("g.png"));
  ASSERT_TRUE(g.ok());
  ASSERT_EQ(g->pixels.type(), CV_32FC3);
  const cv::Vec3f p = g->pixels.at<cv::Vec3f>(3, 3);
  EXPECT_NEAR(p[0], 64 / 255.0, 1e-6);  // 0.25 * 255 = 63.75 rounds to 64.
  EXPECT_FLOAT_EQ(p[0], p[1]);
  EXPECT_FLOAT_EQ(p[0], p[2]);

  // RGBA with a half-transparent pixel: alpha stays unassociated (colour is not darkened).
  cv::Mat rgba(4, 4, CV_32FC4, cv::Scalar(0.8, 0.6, 0.4, 0.5));
  ASSERT_TRUE(WriteImage(dir.File("a.png"), rgba).ok());
  auto with_alpha = ReadImage(dir.File("a.png"), /*keep_alpha=*/true);
  ASSERT_TRUE(with_alpha.ok());
  ASSERT_EQ(with_alpha->pixels.type(), CV_32FC4);
  const cv::Vec4f q = with_alpha->pixels.at<cv::Vec4f>(1, 1);
  EXPECT_NEAR(q[0], 0.8, 1.0 / 255);
  EXPECT_NEAR(q[3], 0.5, 1.0 / 255);
  auto without = ReadImage(dir.File("a.png"));
  ASSERT_TRUE(without.ok());
  EXPECT_EQ(without->pixels.type(), CV_32FC3);
}

TEST(ImageIo, ReadImageLinearDecodesSrgb) {
  TempDir dir;
  cv::Mat rgb(4, 4, CV_32FC3, cv::Scalar(0.5, 0.5, 0.5));
  ASSERT_TRUE(WriteImage(dir.File("m.png"), rgb).ok());
  auto linear = ReadImageLinear(dir.File("m.png"));
  ASSERT_TRUE(linear.ok());
  // 0.5 -> 128/255 encoded -> 0.2158 linear.
  EXPECT_NEAR(linear->at<cv::Vec3f>(0, 0)[0], SrgbToLinear(128.0f / 255.0f), 1e-5);
}

// A texture's alpha: a PNG's is unassociated, so its colour is linearised, then premultiplied;
// an EXR's is associated already and comes back as stored. Without alpha, three channels.
TEST(ImageIo, ReadTextureLinearPremultipliesDisplayAlpha) {
  TempDir dir;
  cv::Mat rgba(4, 6, CV_32FC4, cv::Scalar(0.5, 0.25, 1.0, 0.4));
  const std::string png = dir.File("t.png"), exr = dir.File("t.exr"), rgb = dir.File("rgb.png");
  WriteImageOptions sixteen;
  sixteen.bit_depth = 16;
  ASSERT_TRUE(WriteImage(png, rgba, sixteen).ok());
  ASSERT_TRUE(WriteImage(exr, rgba).ok());
  ASSERT_TRUE(WriteImage(rgb, cv::Mat(4, 6, CV_32FC3, cv::Scalar(0.5, 0.5, 0.5)), sixteen).ok());
  auto from_png = ReadTextureLinear(png);
  ASSERT_TRUE(from_png.ok()) << from_png.status().message();
  ASSERT_EQ(from_png->type(), CV_32FC4);
  const cv::Vec4f p = from_png->at<cv::Vec4f>(2, 3);
  EXPECT_NEAR(p[0], SrgbToLinear(0.5f) * 0.4f, 1e-4);
  EXPECT_NEAR(p[1], SrgbToLinear(0.25f) * 0.4f, 1e-4);
  EXPECT_NEAR(p[2], 0.4f, 1e-4);
  EXPECT_NEAR(p[3], 0.4f, 1e-4);
  auto from_exr = ReadTextureLinear(exr);
  ASSERT_TRUE(from_exr.ok()) << from_exr.status().message();
  const cv::Vec4f e = from_exr->at<cv::Vec4f>(2, 3);
  EXPECT_NEAR(e[0], 0.5f, 1e-3);  // Half precision.
  EXPECT_NEAR(e[3], 0.4f, 1e-3);
  auto opaque = ReadTextureLinear(rgb);
  ASSERT_TRUE(opaque.ok());
  EXPECT_EQ(opaque->type(), CV_32FC3);
  EXPECT_NEAR(opaque->at<cv::Vec3f>(0, 0)[0], SrgbToLinear(0.5f), 1e-4);
}

TEST(ImageIo, ErrorsNameTheFile) {
  TempDir dir;
  auto missing = ReadImage(dir.File("nope.png"));
  ASSERT_FALSE(missing.ok());
  EXPECT_EQ(missing.status().code(), StatusCode::kNotFound);
  EXPECT_NE(missing.status().message().find("nope.png"), std::string::npos);

  const std::string fake = dir.File("fake.png");
  std::ofstream(fake) << "not a png";
  auto corrupt = ReadImage(fake);
  ASSERT_FALSE(corrupt.ok());
  EXPECT_NE(corrupt.status().message().find(fake), std::string::npos);
  EXPECT_EQ(corrupt.status().message().find('\n'), std::string::npos);

  const Status unwritable = WriteImage("/nonexistent_nrt/out.png", cv::Mat(4, 4, CV_32FC3));
  EXPECT_FALSE(unwritable.ok());
  EXPECT_NE(unwritable.message().find("/nonexistent_nrt/out.png"), std::string::npos);

  EXPECT_FALSE(WriteImage(dir.File("x.png"), cv::Mat(4, 4, CV_8UC3)).ok());
  EXPECT_FALSE(WriteImage(dir.File("x.unknownext"), cv::Mat(4, 4, CV_32FC3)).ok());
  // Nothing partial was left behind.
  EXPECT_FALSE(std::filesystem::exists(dir.File("x.png")));
  EXPECT_FALSE(std::filesystem::exists(dir.File("x.unknownext")));
}

TEST(ImageIo, ClampsAndPatchesNanForDisplayFormats) {
  TempDir dir;
  cv::Mat rgb(2, 2, CV_32FC3, cv::Scalar(2.0, -1.0, std::nan("")));
  ASSERT_TRUE(WriteImage(dir.File("c.png"), rgb).ok());
  auto image = ReadImage(dir.File("c.png"));
  ASSERT_TRUE(image.ok());
  const cv::Vec3f p = image->pixels.at<cv::Vec3f>(0, 0);
  EXPECT_FLOAT_EQ(p[0], 1.0f);
  EXPECT_FLOAT_EQ(p[1], 0.0f);
  EXPECT_FLOAT_EQ(p[2], 0.0f);
}

}  // namespace
}  // namespace nrt
