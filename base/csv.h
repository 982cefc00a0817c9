// The one CSV reader and writer of the project's tables (motions.csv,
// validation.csv, overlap.csv): a fixed header line, then rows of
// comma-separated fields (no quoting: a field holds no comma, quote or line
// break), CRLF or LF, blank lines skipped.
#pragma once

#include <string>
#include <vector>

namespace colmap_lidar {

struct CsvRow {
  int line_number = 0;  // in the file, the header being line 1
  std::vector<std::string> fields;
};

// The rows of the table at `path`, each with as many fields as the header.
// `what` names the table in messages ("relative-motion table"). Throws
// std::runtime_error "PATH: cannot open the WHAT", "PATH: not a WHAT:
// header '...', expected '...'" or "PATH:LINE: N fields, expected M".
std::vector<CsvRow> ReadCsvTable(const std::string& path, const std::string& header,
                                 const std::string& what);

// Field k (0-based) of `row` as a finite number; throws std::runtime_error
// "PATH:LINE: field K+1 'TEXT' is not a finite number".
double CsvNumber(const std::string& path, const CsvRow& row, size_t k);

// CheckReplaceable for a table: a file at `path` may be replaced only if its
// first line is `header` (a WHAT this project wrote). Throws
// std::runtime_error "PATH: exists and is not the WHAT ...; it is kept".
void CheckCsvTableReplaceable(const std::string& path, const std::string& what,
                              const std::string& header);

// Writes `header` and then each row, its fields joined by commas, through
// WriteFileAtomically(path, "the " + what). Every row must have as many
// fields as the header and no field a comma, a double quote or a line break
// (the reader does not unquote); else std::invalid_argument "the WHAT: row
// N: ..." and nothing is written. CheckCsvTableReplaceable first.
void WriteCsvTable(const std::string& path, const std::string& what, const std::string& header,
                   const std::vector<std::vector<std::string>>& rows);

// `value` formatted by printf's `format` ("%.17g", "%.6f"), as a CSV field.
std::string CsvField(const char* format, double value);

}  // namespace colmap_lidar
