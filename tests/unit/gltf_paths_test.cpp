// External glTF URIs resolve only inside the file's own folder, with "..", "." and symlinks
// resolved first: the daemon's --scene-root relies on it.
#include <gtest/gtest.h>

#include <unistd.h>

#include <filesystem>
#include <fstream>

#include "epivol/Error.h"
#include "epivol/Scene.h"

namespace fs = std::filesystem;

namespace {

struct Tree {
  fs::path root = fs::temp_directory_path() / ("epivol_paths_" + std::to_string(getpid()));
  Tree() {
    fs::remove_all(root);
    fs::create_directories(root / "scene");
    fs::create_directories(root / "outside");
    std::ofstream(root / "outside" / "data.bin") << "SECRET";
  }
  ~Tree() { fs::remove_all(root); }
  fs::path gltf(const std::string& name, const std::string& uri) const {
    const fs::path p = root / "scene" / name;
    std::ofstream(p) << R"({"asset":{"version":"2.0"},"buffers":[{"uri":")" << uri
                     << R"(","byteLength":6}]})";
    return p;
  }
};

std::string errorOf(const fs::path& p) {
  try {
    epivol::loadGltf(p);
  } catch (const epivol::Error& e) {
    return e.what();
  }
  return {};
}

TEST(GltfPaths, DotDotOutOfTheFolderIsRefused) {
  Tree t;
  const std::string e = errorOf(t.gltf("up.gltf", "../outside/data.bin"));
  EXPECT_NE(e.find("up.gltf"), std::string::npos) << e;
  EXPECT_NE(e.find("not found"), std::string::npos) << e;
}

TEST(GltfPaths, SymlinkOutOfTheFolderIsRefused) {
  Tree t;
  fs::create_symlink(t.root / "outside" / "data.bin", t.root / "scene" / "link.bin");
  const std::string e = errorOf(t.gltf("link.gltf", "link.bin"));
  EXPECT_NE(e.find("not found"), std::string::npos) << e;
}

TEST(GltfPaths, AbsoluteUriIsRefused) {
  Tree t;
  const std::string e = errorOf(t.gltf("abs.gltf", (t.root / "outside" / "data.bin").string()));
  EXPECT_NE(e.find("not found"), std::string::npos) << e;
}

}  // namespace
