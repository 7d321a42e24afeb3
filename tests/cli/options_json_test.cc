#include "cli/common/options_json.h"

#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

namespace nrt::cli {
namespace {

TEST(ApplyTrackerOptions, ReadsTheFoldMirrorSettings) {
  const nlohmann::json j = nlohmann::json::parse(R"({"find_mirrored": false,
      "max_mirrored_jump_fraction": 0.2,
      "fold_mirror": {"max_angle_deg": 3, "min_cell_ncc": 0.9, "max_depth_cells": 4}})");
  TrackerOptions o;
  ASSERT_TRUE(ApplyTrackerOptions(j, "p.json", "", &o).ok());
  EXPECT_FALSE(o.find_mirrored);
  EXPECT_DOUBLE_EQ(o.max_mirrored_jump_fraction, 0.2);
  EXPECT_DOUBLE_EQ(o.fold_mirror.max_angle_deg, 3.0);
  EXPECT_DOUBLE_EQ(o.fold_mirror.min_cell_ncc, 0.9);
  EXPECT_EQ(o.fold_mirror.max_depth_cells, 4);
  // Left as they were.
  EXPECT_DOUBLE_EQ(o.fold_mirror.min_taken_ncc, FoldMirrorOptions().min_taken_ncc);
}

TEST(ApplyTrackerOptions, AnUnknownFoldMirrorKeyIsNamed) {
  const nlohmann::json j = nlohmann::json::parse(R"({"fold_mirror": {"max_angel_deg": 3}})");
  TrackerOptions o;
  const Status s = ApplyTrackerOptions(j, "p.json", "", &o);
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message().find("max_angel_deg"), std::string::npos) << s.message();
}

}  // namespace
}  // namespace nrt::cli
