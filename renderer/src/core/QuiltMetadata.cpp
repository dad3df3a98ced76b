#include "epivol/QuiltMetadata.h"

#include <cctype>
#include <cmath>
#include <regex>

#include <nlohmann/json.hpp>

#include "epivol/Error.h"
#include "epivol/ImageIO.h"

namespace epivol {

QuiltMetadata quiltMetadata(const QuiltLayout& layout) {
  QuiltMetadata q;
  q.viewX = layout.cols;
  q.viewY = layout.rows;
  q.viewTotal = layout.views;
  q.aspect = layout.aspect;
  return q;
}

std::optional<QuiltMetadata> parseQuiltSuffix(const std::filesystem::path& path) {
  // The last suffix in the stem wins: "seq_qs8x6a0.75" and "seq_0003_qs8x6a0.75" alike.
  static const std::regex kSuffix("_qs([0-9]{1,6})x([0-9]{1,6})a([0-9]+(\\.[0-9]+)?)");
  const std::string stem = path.stem().string();
  std::smatch match, last;
  bool found = false;
  for (auto it = stem.cbegin(); std::regex_search(it, stem.cend(), match, kSuffix);
       it = match.suffix().first) {
    last = match;
    found = true;
  }
  if (!found) return std::nullopt;
  QuiltMetadata q;
  q.viewX = std::stoi(last[1].str());
  q.viewY = std::stoi(last[2].str());
  q.viewTotal = q.viewX * q.viewY;
  q.aspect = std::stod(last[3].str());
  if (q.viewX < 1 || q.viewY < 1 || !(q.aspect > 0)) return std::nullopt;
  return q;
}

std::filesystem::path quiltSidecarPath(const std::filesystem::path& quilt) {
  std::filesystem::path sidecar = quilt;
  sidecar.replace_extension(".json");
  return sidecar;
}

std::string quiltSidecarJson(const QuiltMetadata& q) {
  nlohmann::ordered_json j;
  j["quilt_settings"] = {{"viewX", q.viewX},
                         {"viewY", q.viewY},
                         {"viewTotal", q.viewTotal},
                         {"aspect", q.aspect},
                         {"invertViews", q.invertViews}};
  j["focus"] = q.focus;
  j["zoom"] = q.zoom;
  return j.dump(2) + "\n";
}

QuiltMetadata parseQuiltSidecar(std::string_view text, const std::string& what) {
  const auto bad = [&](const std::string& message) {
    return Error(what + ": " + message, ErrorKind::BadInput);
  };
  const nlohmann::json j = nlohmann::json::parse(text, nullptr, false);
  if (j.is_discarded() || !j.is_object()) throw bad("not a JSON object");
  if (!j.contains("quilt_settings") || !j["quilt_settings"].is_object())
    throw bad("no quilt_settings object");
  const nlohmann::json& s = j["quilt_settings"];
  const auto integer = [&](const char* key) {
    if (!s.contains(key) || !s[key].is_number_integer() || s[key].get<long long>() < 1 ||
        s[key].get<long long>() > 1 << 20)
      throw bad(std::string("quilt_settings.") + key + " must be a positive integer");
    return s[key].get<int>();
  };
  const auto number = [&](const nlohmann::json& o, const char* key, const char* path,
                          double fallback) {
    if (!o.contains(key)) return fallback;
    if (!o[key].is_number() || !std::isfinite(o[key].get<double>()))
      throw bad(std::string(path) + " must be a number");
    return o[key].get<double>();
  };
  QuiltMetadata q;
  q.viewX = integer("viewX");
  q.viewY = integer("viewY");
  q.viewTotal = integer("viewTotal");
  if (q.viewTotal > q.viewX * q.viewY)
    throw bad("quilt_settings.viewTotal " + std::to_string(q.viewTotal) + " exceeds the " +
              std::to_string(q.viewX) + "x" + std::to_string(q.viewY) + " tiles");
  q.aspect = number(s, "aspect", "quilt_settings.aspect", 0);
  if (!(q.aspect > 0)) throw bad("quilt_settings.aspect must be a number > 0");
  // Looking Glass tools write invertViews as a boolean or as 0/1.
  if (s.contains("invertViews")) {
    const nlohmann::json& inv = s["invertViews"];
    if (inv.is_boolean()) q.invertViews = inv.get<bool>();
    else if (inv.is_number_integer()) q.invertViews = inv.get<long long>() != 0;
    else throw bad("quilt_settings.invertViews must be a boolean or 0/1");
  }
  q.focus = number(j, "focus", "focus", 0);
  q.zoom = number(j, "zoom", "zoom", 1);
  return q;
}

void writeQuilt(const std::filesystem::path& path, const ImageF& image,
                const QuiltMetadata& metadata, bool withDepth) {
  std::string ext = path.extension().string();
  for (char& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  if (ext == ".exr") {
    writeFileAtomic(path, encodeExr(image, withDepth, metadata));
  } else {
    writeImage(path, image, withDepth);
  }
  writeFileAtomic(quiltSidecarPath(path), quiltSidecarJson(metadata));
}

}  // namespace epivol
