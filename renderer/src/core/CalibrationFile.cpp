// loadCalibration: the file half of Calibration.h. It lives in epivol_core, apart from the
// parser (epivol_calibration), so the wire protocol can link the parser without any file I/O.
#include <fstream>
#include <sstream>

#include "epivol/Calibration.h"
#include "epivol/Error.h"

namespace epivol {

Calibration loadCalibration(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error("calibration: cannot read '" + path + "'", ErrorKind::BadInput);
  std::ostringstream s;
  s << in.rdbuf();
  try {
    return parseCalibration(s.str());
  } catch (const Error& e) {
    throw Error(path + ": " + e.what(), e.kind());
  }
}

}  // namespace epivol
