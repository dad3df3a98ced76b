#pragma once
// Resolve shading (beyond the thesis, `--shading resolve`). With source shading (the thesis's
// way) a layer's colour is shaded at the source pixel centres and the interpolator blends it
// between them, so texture detail finer than a source pixel is resampled twice and blurs. With
// resolve shading the source layers carry texture coordinates and material instead
// (shaders/source_sample.glsl), the compute interpolator blends those (interpolate.comp.glsl,
// RESOLVE) into attribute lines beside the volume, and one pass over the volume
// (shaders/resolve.comp.glsl) shades every texel from them: the material's texture sampled at
// the interpolated coordinates with the level of detail of the output view, times ambient +
// Lambert. It writes the volume's colour lines in the layout the source shading leaves, so
// everything that reads the volume is unchanged.
//
// Attribute texel (RGBA16UI, 8 bytes as the colour texel, written in one store): the depth key;
// u and v, the coordinates wrapped into [0, 1) in 14 bits each (1/8 texel of a 2048 texture);
// material << ndlBits | n.l (unorm ndlBits), the material index taking as few bits as the scene
// needs (at most 16 materials); and the level of detail in 1/16 levels (0..16) in the words'
// spare bits (quarter levels cost 8 dB on one-texel noise at the source views). The
// source pass takes the texture's footprint per pixel along x and y from the derivatives of its
// coordinates, as hardware would (one-sided steps between output texels went wrong across the UV
// seams of real models: 35 dB against 65 at DamagedHelmet's source view); the interpolator
// stretches the x part by each view's foreshortening of the quad. (A separate byte per texel for
// the level cost a second store per win: 30 % more interpolation time on llvmpipe.)
#include <algorithm>
#include <cmath>
#include <string>

#include "ResidentScene.h"
#include "epipolar/VolumeContract.h"
#include "gl/Textures.h"
#include "pipelines/Pipeline.h"

namespace epivol {

// Whether a scene's materials fit the attribute texel and the resolve pass.
struct ResolveFit {
  int ndlBits = 0;     // bits of the Lambert term: 12 less the material index's
  std::string whyNot;  // empty when it fits
};

inline ResolveFit resolveFit(const ResidentScene& scene) {
  constexpr int kMinNdlBits = 8, kMaxTextureGroups = 8;
  const int materials = static_cast<int>(scene.materials().size());
  int materialBits = 0;
  while ((1 << materialBits) < materials) ++materialBits;
  ResolveFit fit{12 - materialBits, ""};
  if (fit.ndlBits < kMinNdlBits)
    fit.whyNot = std::to_string(materials) + " materials (at most " +
                 std::to_string(1 << (12 - kMinNdlBits)) + ")";
  else if (scene.textureGroups().size() > kMaxTextureGroups)
    fit.whyNot = std::to_string(scene.textureGroups().size()) + " texture sizes (at most " +
                 std::to_string(kMaxTextureGroups) + ")";
  return fit;
}

class ResolveShading {
 public:
  explicit ResolveShading(ProgramCache& programs) : programs_(programs) {}

  // What the compute interpolator writes this frame: the attribute lines (RGBA16UI, cleared to
  // empty), with the Lambert term's bits.
  struct Targets {
    const gl::Texture* attributes = nullptr;
    const gl::Buffer* buffer = nullptr;  // the storage behind `attributes`
    int ndlBits = 0;
  };
  Targets beginFrame(FrameInputs& in, int ndlBits) {
    const std::uint64_t texels = in.volume.texels();
    if (texels != texels_) {
      texels_ = texels;
      view_ = gl::Texture{gl::NoCreate};
      attributes_ = gl::Buffer{};
      glBindBuffer(GL_SHADER_STORAGE_BUFFER, attributes_.id());
      glBufferData(GL_SHADER_STORAGE_BUFFER, static_cast<GLsizeiptr>(texels * 8), nullptr, GL_DYNAMIC_COPY);
      view_ = gl::makeBufferTexture(attributes_, GL_RGBA16UI);
    }
    const GLuint zero = 0;
    glBindBuffer(GL_SHADER_STORAGE_BUFFER, attributes_.id());
    glClearBufferData(GL_SHADER_STORAGE_BUFFER, GL_R32UI, GL_RED_INTEGER, GL_UNSIGNED_INT, &zero);
    glBindBuffer(GL_SHADER_STORAGE_BUFFER, 0);
    in.memory["resolve_attributes"] = texels_ * 8;
    return {&view_, &attributes_, ndlBits};
  }

  // Shades every texel of the volume's colour lines (`lines`, its RGBA16UI view) from the
  // attribute lines, after the last layer.
  void shade(FrameInputs& in, const gl::Texture& lines, int ndlBits) {
    const ResidentScene& scene = in.scene;
    const auto& groups = scene.textureGroups();
    const int materials = static_cast<int>(scene.materials().size());
    const auto& prog = programs_.get({{{GL_COMPUTE_SHADER, "resolve.comp.glsl"}},
                                      {"MATERIALS " + std::to_string(materials),
                                       "TEXTURE_GROUPS " + std::to_string(groups.size()),
                                       "NDL_BITS " + std::to_string(ndlBits)}});
    prog.use();
    in.setShading(prog);
    prog.set("uDims", glm::uvec3(in.options.width, in.volume.views(), in.options.height));
    uploadMaterials(scene);
    glBindBufferBase(GL_UNIFORM_BUFFER, 0, materials_.id());
    for (size_t g = 0; g < groups.size(); ++g) {
      glActiveTexture(GL_TEXTURE0 + static_cast<GLenum>(g));
      glBindTexture(GL_TEXTURE_2D_ARRAY, groups[g].array.id());
    }
    glActiveTexture(GL_TEXTURE0);
    glBindImageTexture(0, view_.id(), 0, GL_FALSE, 0, GL_READ_ONLY, GL_RGBA16UI);
    glBindImageTexture(1, lines.id(), 0, GL_FALSE, 0, GL_WRITE_ONLY, GL_RGBA16UI);
    glDispatchCompute(static_cast<GLuint>((in.options.width + 63) / 64),
                      static_cast<GLuint>(in.volume.views()), static_cast<GLuint>(in.options.height));
    glMemoryBarrier(GL_SHADER_IMAGE_ACCESS_BARRIER_BIT | GL_SHADER_STORAGE_BARRIER_BIT |
                    GL_BUFFER_UPDATE_BARRIER_BIT);
    in.timer.mark("resolve");
  }

 private:
  // std140 MaterialEntry of resolve.comp.glsl.
  struct MaterialEntry {
    glm::vec4 baseColor;
    glm::ivec2 texture;  // group (-1: none), layer
    float logSize;       // log2 of the texture's larger side
    float pad;
  };

  void uploadMaterials(const ResidentScene& scene) {
    std::vector<MaterialEntry> table;
    for (int m = 0; m < static_cast<int>(scene.materials().size()); ++m) {
      const auto [group, layer] = scene.materialTexture(m);
      const auto& groups = scene.textureGroups();
      const float logSize =
          group >= 0 ? std::log2(static_cast<float>(std::max(groups[static_cast<size_t>(group)].width,
                                                              groups[static_cast<size_t>(group)].height)))
                     : 0.0f;
      table.push_back({scene.materials()[static_cast<size_t>(m)].baseColor, glm::ivec2(group, layer), logSize, 0.0f});
    }
    glBindBuffer(GL_UNIFORM_BUFFER, materials_.id());
    glBufferData(GL_UNIFORM_BUFFER, static_cast<GLsizeiptr>(table.size() * sizeof(MaterialEntry)),
                 table.data(), GL_DYNAMIC_DRAW);
    glBindBuffer(GL_UNIFORM_BUFFER, 0);
  }

  ProgramCache& programs_;
  gl::Buffer attributes_{gl::NoCreate}, materials_;
  gl::Texture view_{gl::NoCreate};
  std::uint64_t texels_ = 0;
};

}  // namespace epivol
