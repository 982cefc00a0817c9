// KITTI odometry 02 end to end, as a new user runs it (the pipeline on
// real scans, with COLMAP's extraction and matching): the sample lives in
// ../shared/data/kitti_odom_seq02 (non-commercial, never copied into the
// repository); without it every test here is skipped, saying so.
#include <filesystem>
#include <iostream>
#include <string>
#include <utility>

#include <gtest/gtest.h>

#include "colmap_ext/rig_config.h"
#include "colmap_ext/sparse_model.h"
#include "eval/evaluation.h"
#include "tests/test_support.h"

namespace colmap_lidar {
namespace {

namespace fs = std::filesystem;
using test::TempDir;

// KITTI 02 (../shared/data/kitti_odom_seq02; skipped, saying so, where it
// is absent) as a new user runs it: converted, rig.json with KITTI's own
// calibration and no sigma, COLMAP's extraction and exhaustive matching,
// then the mapper at its defaults and once more with the extrinsic fixed on
// a copy of the same database (the cycle check off in both: at 0.1 m it
// rejects most of KITTI's motions, BENCHMARKS.md). Issue 16: the extrinsic
// stays within 3 cm / 0.1 degree of the calibration, and the model is at
// least as accurate as with it fixed. Measured on one database over 8
// RANSAC seeds (rounds until the extrinsic settles, at most 16): the
// rounds move the extrinsic by centimetres, the calibration test takes it
// back (gain 0.6-6.2%), rigid ATE 41.1-58.5 mm against 52.3-63.0 mm fixed,
// scale error 0.43-0.64% against 0.57-0.70% (docs/BENCHMARKS.md, issue 16,
// seventh part).
TEST(KittiSequence, OnKittiTheCalibrationStaysAndTheModelIsAsAccurateAsWithItFixed) {
  const std::string kitti = COLMAP_LIDAR_SHARED_DIR "/data/kitti_odom_seq02";
  if (!fs::is_directory(kitti)) {
    GTEST_SKIP() << "KITTI sample not found at " << kitti << "; skipping";
  }
  const std::string colmap = test::ColmapExecutable();
  if (colmap.empty()) GTEST_SKIP() << "colmap is not installed";
  TempDir dir;
  const std::string dataset = dir.File("dataset");
  const std::string tools = COLMAP_LIDAR_TOOLS_DIR;
  const std::string mapper = std::string(test::kColmapEnv) + COLMAP_LIDAR_MAPPER_EXE;
  test::CommandResult r = test::RunCommand(tools + "/colmap_lidar_convert_kitti --kitti_path " +
                                           kitti + " --output_path " + dataset);
  ASSERT_EQ(r.exit_code, 0) << r.out << r.err;
  r = test::RunCommand(mapper + " extract_and_match --dataset_path " + dataset +
                       " --pair_selection exhaustive --num_threads 2");
  ASSERT_EQ(r.exit_code, 0) << r.out << r.err;
  for (const std::string suffix : {"", "-wal", "-shm"}) {
    const std::string from = dataset + "/database.db" + suffix;
    if (fs::exists(from)) fs::copy_file(from, dir.File("fixed.db" + suffix));
  }
  const std::string inputs = " --image_path " + dataset + "/images --lidar_path " + dataset +
                             "/lidar --rig_config " + dataset +
                             "/rig.json --Validation.cycle_check 0 --num_threads 2";
  const test::CommandResult refined = test::RunCommand(
      mapper + " --database_path " + dataset + "/database.db --output_path " +
      dir.File("refined") + inputs);
  ASSERT_EQ(refined.exit_code, 0) << refined.out << refined.err;
  r = test::RunCommand(mapper + " --database_path " + dir.File("fixed.db") + " --output_path " +
                       dir.File("fixed") + inputs + " --BundleAdjustment.fix_lidar_from_rig");
  ASSERT_EQ(r.exit_code, 0) << r.out << r.err;
  const SparseModel truth = ReadSparseModel(dataset + "/ground_truth");
  const RigConfig calibration = ReadRigConfig(dataset + "/ground_truth/rig.json");
  auto evaluate = [&](const std::string& output) {
    return EvaluateModel(ReadSparseModel(output + "/0"), truth,
                         ReadRigConfig(output + "/0/rig.json"), calibration);
  };
  const ModelEvaluation with_refined = evaluate(dir.File("refined"));
  const ModelEvaluation with_fixed = evaluate(dir.File("fixed"));
  ASSERT_TRUE(with_refined.rigid.has_value()) << with_refined.alignment_failure;
  ASSERT_TRUE(with_fixed.rigid.has_value()) << with_fixed.alignment_failure;
  for (const auto& [name, e] : {std::pair{"refined", &with_refined}, {"fixed", &with_fixed}}) {
    std::cout << name << ": rigid ATE " << e->rigid->ate_rmse_m << " m, scale error "
              << e->similarity->scale_error << "\n";
  }
  ASSERT_TRUE(with_refined.rig.has_value() && with_refined.rig->lidar_from_rig.has_value())
      << with_refined.rig_failure;
  const PoseError& extrinsic = *with_refined.rig->lidar_from_rig;
  std::cout << "lidar_from_rig from KITTI's calibration: " << extrinsic.translation_error_m
            << " m, " << extrinsic.rotation_error_deg << " deg\n";
  EXPECT_LT(extrinsic.translation_error_m, 0.03) << refined.out;
  EXPECT_LT(extrinsic.rotation_error_deg, 0.1) << refined.out;
  EXPECT_EQ(with_refined.num_registered, with_fixed.num_registered);
  EXPECT_LE(with_refined.rigid->ate_rmse_m, with_fixed.rigid->ate_rmse_m) << refined.out;
  EXPECT_LE(with_refined.similarity->scale_error, with_fixed.similarity->scale_error)
      << refined.out;
}

}  // namespace
}  // namespace colmap_lidar
