#include "core/template_pca.h"

#include <gtest/gtest.h>

namespace nrt {
namespace {

cv::Mat Pattern(int seed) {
  cv::Mat m(12, 10, CV_32FC1);
  cv::RNG rng(seed);
  rng.fill(m, cv::RNG::UNIFORM, 0.0, 1.0);
  return m;
}

TEST(TemplatePca, KeepsTheComponentsThatCarryTheEnergy) {
  // 30 templates a + s b + t c with a, b, c fixed patterns and (s, t) varying, plus noise a
  // hundred times weaker: two components carry all but a sliver of the variance.
  const cv::Mat a = Pattern(1), b = Pattern(2), c = Pattern(3);
  cv::RNG rng(7);
  std::vector<cv::Mat> templates;
  for (int k = 0; k < 30; ++k) {
    cv::Mat noise(a.size(), CV_32FC1);
    rng.fill(noise, cv::RNG::NORMAL, 0.0, 0.002);
    templates.push_back(a + rng.uniform(-0.5, 0.5) * b + rng.uniform(-0.3, 0.3) * c + noise);
  }
  const PcaTemplates pca = ProjectTemplates(templates, 0.95);
  EXPECT_EQ(pca.num_bases, 2);
  ASSERT_EQ(pca.templates.size(), templates.size());
  for (size_t k = 0; k < templates.size(); ++k) {
    ASSERT_EQ(pca.templates[k].size(), templates[k].size());
    // What is lost is the noise: a few of its sigma at most.
    EXPECT_LT(cv::norm(pca.templates[k], templates[k], cv::NORM_INF), 0.02) << k;
  }
  // A stricter energy keeps more components (the noise's).
  EXPECT_GT(ProjectTemplates(templates, 0.999999).num_bases, 2);
}

TEST(TemplatePca, EqualTemplatesNeedNoComponent) {
  const cv::Mat a = Pattern(4);
  const PcaTemplates pca = ProjectTemplates({a, a.clone(), a.clone()}, 0.95);
  EXPECT_EQ(pca.num_bases, 0);
  for (const cv::Mat& t : pca.templates) EXPECT_LT(cv::norm(t, a, cv::NORM_INF), 1e-6);
  EXPECT_EQ(ProjectTemplates({a}, 0.95).num_bases, 0);
  EXPECT_TRUE(ProjectTemplates({}, 0.95).templates.empty());
}

}  // namespace
}  // namespace nrt
