#include "epivol/protocol/Devices.h"

#include <array>
#include <string>

namespace epivol::protocol {
namespace {

// Grid, quilt size and aspect as Looking Glass publishes them for each display (docs/DEVICES.md
// names the pages). The tile is the quilt size divided by the grid, rounded down as the vendor's
// tools do, so 4096 / 5 gives 819-pixel tiles and a 4095-pixel quilt. The view cone is the
// 40 degrees that Looking Glass calibrations ship as viewCone; a unit's own calibration may say
// otherwise, and --view-cone or an explicit baseline overrides it.
constexpr std::array kPresets{
    DevicePreset{"portrait", "Looking Glass Portrait", 8, 6, 420, 560, 48, 0.75, 40, 3360, 3360},
    DevicePreset{"go", "Looking Glass Go", 11, 6, 372, 682, 66, 0.5625, 40, 4092, 4092},
    DevicePreset{"16in", "Looking Glass 16\" (landscape)", 5, 9, 819, 455, 45, 16.0 / 9.0, 40,
                 4096, 4096},
    DevicePreset{"32in", "Looking Glass 32\" (landscape)", 5, 9, 1638, 910, 45, 16.0 / 9.0, 40,
                 8192, 8192},
    DevicePreset{"16in-spatial", "Looking Glass 16\" Spatial Display (landscape)", 7, 7, 857, 857,
                 49, 16.0 / 9.0, 40, 5999, 5999},
};

}  // namespace

std::span<const DevicePreset> devicePresets() { return kPresets; }

const DevicePreset* findDevice(std::string_view name) {
  for (const DevicePreset& preset : kPresets) {
    if (preset.name == name) return &preset;
  }
  return nullptr;
}

std::string_view deviceNameList() {
  static const std::string list = [] {
    std::string out;
    for (const DevicePreset& preset : kPresets) {
      if (!out.empty()) out += ", ";
      out += preset.name;
    }
    return out;
  }();
  return list;
}

}  // namespace epivol::protocol
