// The one CSV reader of the project's tables.
#include "base/csv.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "tests/test_support.h"

namespace colmap_lidar {
namespace {

using ::testing::HasSubstr;

std::string ErrorOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const std::exception& e) {
    return e.what();
  }
  return "";
}

TEST(Csv, RowsComeWithTheirLineNumbersWhateverTheLineEndings) {
  test::TempDir dir;
  const std::string path = dir.File("t.csv");
  test::WriteStringToFile(path, "a,b,c\r\n1,x,2.5\r\n\r\n3,y,-1e-3\n");
  const std::vector<CsvRow> rows = ReadCsvTable(path, "a,b,c", "test table");
  ASSERT_EQ(rows.size(), 2u);
  EXPECT_EQ(rows[0].line_number, 2);
  EXPECT_EQ(rows[1].line_number, 4);
  EXPECT_EQ(rows[1].fields, (std::vector<std::string>{"3", "y", "-1e-3"}));
  EXPECT_DOUBLE_EQ(CsvNumber(path, rows[0], 2), 2.5);
  EXPECT_DOUBLE_EQ(CsvNumber(path, rows[1], 2), -1e-3);
}

TEST(Csv, BadTablesAreNamedWithTheFileAndTheLine) {
  test::TempDir dir;
  const std::string path = dir.File("t.csv");
  EXPECT_THAT(ErrorOf([&] { ReadCsvTable(path, "a,b", "test table"); }),
              HasSubstr(path + ": cannot open the test table"));
  test::WriteStringToFile(path, "a,c\n1,2\n");
  EXPECT_THAT(ErrorOf([&] { ReadCsvTable(path, "a,b", "test table"); }),
              HasSubstr(path + ": not a test table: header 'a,c', expected 'a,b'"));
  test::WriteStringToFile(path, "a,b\n1,2\n1,2,3\n");
  EXPECT_THAT(ErrorOf([&] { ReadCsvTable(path, "a,b", "test table"); }),
              HasSubstr(path + ":3: 3 fields, expected 2"));
  test::WriteStringToFile(path, "a,b\n1,2x\n4,nan\n");
  const std::vector<CsvRow> rows = ReadCsvTable(path, "a,b", "test table");
  EXPECT_THAT(ErrorOf([&] { CsvNumber(path, rows[0], 1); }),
              HasSubstr(path + ":2: field 2 '2x' is not a finite number"));
  EXPECT_THAT(ErrorOf([&] { CsvNumber(path, rows[1], 1); }),
              HasSubstr(path + ":3: field 2 'nan' is not a finite number"));
}

}  // namespace
}  // namespace colmap_lidar
