#include "base/csv.h"

#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include "base/atomic_file.h"

namespace colmap_lidar {

namespace {

// Every field, an empty last one too ("a,b," is three fields: the
// validation table's rejected_by is empty for a valid pair).
std::vector<std::string> SplitFields(const std::string& line) {
  std::vector<std::string> fields;
  size_t start = 0;
  for (size_t comma = line.find(','); comma != std::string::npos; comma = line.find(',', start)) {
    fields.push_back(line.substr(start, comma - start));
    start = comma + 1;
  }
  fields.push_back(line.substr(start));
  return fields;
}

}  // namespace

std::vector<CsvRow> ReadCsvTable(const std::string& path, const std::string& header,
                                 const std::string& what) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error(path + ": cannot open the " + what);
  std::string line;
  std::getline(in, line);
  if (!line.empty() && line.back() == '\r') line.pop_back();
  if (line != header) {
    throw std::runtime_error(path + ": not a " + what + ": header '" + line + "', expected '" +
                             header + "'");
  }
  const size_t num_fields = SplitFields(header).size();
  std::vector<CsvRow> rows;
  for (int line_number = 2; std::getline(in, line); ++line_number) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.empty()) continue;
    CsvRow row{line_number, SplitFields(line)};
    if (row.fields.size() != num_fields) {
      throw std::runtime_error(path + ":" + std::to_string(line_number) + ": " +
                               std::to_string(row.fields.size()) + " fields, expected " +
                               std::to_string(num_fields));
    }
    rows.push_back(std::move(row));
  }
  return rows;
}

double CsvNumber(const std::string& path, const CsvRow& row, size_t k) {
  const std::string& text = row.fields.at(k);
  size_t used = 0;
  double value = 0;
  try {
    value = std::stod(text, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used != text.size() || text.empty() || !std::isfinite(value)) {
    throw std::runtime_error(path + ":" + std::to_string(row.line_number) + ": field " +
                             std::to_string(k + 1) + " '" + text + "' is not a finite number");
  }
  return value;
}

void CheckCsvTableReplaceable(const std::string& path, const std::string& what,
                              const std::string& header) {
  CheckReplaceable(path, "the " + what, [&](std::istream& in) {
    std::string first;
    std::getline(in, first);
    if (!first.empty() && first.back() == '\r') first.pop_back();
    return first == header;
  });
}

void WriteCsvTable(const std::string& path, const std::string& what, const std::string& header,
                   const std::vector<std::vector<std::string>>& rows) {
  CheckCsvTableReplaceable(path, what, header);
  const size_t num_fields = SplitFields(header).size();
  for (size_t r = 0; r < rows.size(); ++r) {
    const std::string where = "the " + what + ": row " + std::to_string(r + 1) + ": ";
    if (rows[r].size() != num_fields) {
      throw std::invalid_argument(where + std::to_string(rows[r].size()) + " fields, expected " +
                                  std::to_string(num_fields));
    }
    for (const std::string& field : rows[r]) {
      if (field.find_first_of(",\"\r\n") != std::string::npos) {
        throw std::invalid_argument(where + "field '" + field +
                                    "' holds a comma, a quote or a line break");
      }
    }
  }
  WriteFileAtomically(path, "the " + what, [&](std::ostream& out) {
    out << header << "\n";
    for (const std::vector<std::string>& row : rows) {
      for (size_t k = 0; k < row.size(); ++k) out << (k > 0 ? "," : "") << row[k];
      out << "\n";
    }
  });
}

std::string CsvField(const char* format, double value) {
  char text[64];
  std::snprintf(text, sizeof(text), format, value);
  return text;
}

}  // namespace colmap_lidar
