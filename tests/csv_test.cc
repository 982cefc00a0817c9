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

// An empty last field is a field: the validation table leaves rejected_by
// empty for a valid pair ("...,1,"), and reading it back must not call the
// row short (it did: 11 fields, expected 12).
TEST(Csv, AnEmptyLastFieldIsAField) {
  test::TempDir dir;
  const std::string path = dir.File("t.csv");
  test::WriteStringToFile(path, "a,b,by\n1,2,\n3,4,grid\n,,\n");
  const std::vector<CsvRow> rows = ReadCsvTable(path, "a,b,by", "test table");
  ASSERT_EQ(rows.size(), 3u);
  EXPECT_EQ(rows[0].fields, (std::vector<std::string>{"1", "2", ""}));
  EXPECT_EQ(rows[1].fields, (std::vector<std::string>{"3", "4", "grid"}));
  EXPECT_EQ(rows[2].fields, (std::vector<std::string>{"", "", ""}));
  test::WriteStringToFile(path, "a,b,by\n1,2\n");
  EXPECT_THAT(ErrorOf([&] { ReadCsvTable(path, "a,b,by", "test table"); }),
              HasSubstr(path + ":2: 2 fields, expected 3"));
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

TEST(Csv, AWrittenTableReadsBackFieldForFieldAndBadRowsWriteNothing) {
  test::TempDir dir;
  const std::string path = dir.File("t.csv");
  const double third = 1.0 / 3;
  WriteCsvTable(path, "test table", "name,x,y",
                {{"000001", CsvField("%.17g", third), CsvField("%.6f", 2.5)},
                 {"000002", CsvField("%.17g", -1e-300), "nan"}});
  EXPECT_EQ(test::ReadFileToString(path),
            "name,x,y\n000001,0.33333333333333331,2.500000\n000002,-1e-300,nan\n");
  const std::vector<CsvRow> rows = ReadCsvTable(path, "name,x,y", "test table");
  ASSERT_EQ(rows.size(), 2u);
  EXPECT_EQ(CsvNumber(path, rows[0], 1), third);  // %.17g round-trips a double exactly
  EXPECT_EQ(CsvNumber(path, rows[1], 1), -1e-300);
  // A name with a comma would shift every later field: refused, the table
  // left as it was; likewise a row of the wrong length.
  EXPECT_THAT(ErrorOf([&] { WriteCsvTable(path, "test table", "name,x,y", {{"a,b", "1", "2"}}); }),
              HasSubstr("the test table: row 1: field 'a,b' holds a comma"));
  EXPECT_THAT(ErrorOf([&] { WriteCsvTable(path, "test table", "name,x,y", {{"a", "1", "2"}, {"b", "1"}}); }),
              HasSubstr("the test table: row 2: 2 fields, expected 3"));
  EXPECT_EQ(ReadCsvTable(path, "name,x,y", "test table").size(), 2u);
}

}  // namespace
}  // namespace colmap_lidar
