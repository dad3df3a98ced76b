#pragma once
// Display presets: the quilt a Looking Glass display reads, in one table that the offline CLI
// (`--device`, `--list-devices`), the reference client and the daemon (`render.device`) share.
// Pure data, no I/O. Sources and the view cone's reasoning: docs/DEVICES.md.
#include <span>
#include <string_view>

namespace epivol::protocol {

struct DevicePreset {
  std::string_view name;   // what --device and render.device take
  std::string_view label;  // the product's name
  int cols = 0;            // quilt grid
  int rows = 0;
  int tileWidth = 0;       // pixels of one view: floor(quilt size / cols or rows)
  int tileHeight = 0;
  int views = 0;           // cols * rows: every tile is a view
  double aspect = 0;       // the display's width / height: the views' projection aspect
  double viewConeDeg = 0;  // the display's view cone: baseline = 2 D tan(cone / 2) at focus D
  int quiltWidth = 0;      // the vendor's quilt size; cols * tileWidth is at most this
  int quiltHeight = 0;
};

std::span<const DevicePreset> devicePresets();
// nullptr when the name is not a preset.
const DevicePreset* findDevice(std::string_view name);
// "portrait, go, ..." for error messages and help.
std::string_view deviceNameList();

}  // namespace epivol::protocol
