#pragma once
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <string>
#include <vector>

#include "epipolar/ResolveShading.h"
#include "epipolar/SourceLayers.h"
#include "epipolar/SourceSet.h"
#include "epipolar/VolumeContract.h"
#include "epivol/Error.h"
#include "gl/Textures.h"

#include <spdlog/spdlog.h>

namespace epivol {

// The compute interpolator (shaders/interpolate.comp.glsl): CaptureActivePixels and
// DrawDepthLayer in one dispatch per layer, one workgroup per epipolar plane, the invocations of
// a workgroup each owning whole view lines, so visibility needs neither a rasterizer nor atomics.
// Each texel of the Lines volume holds its nearest depth key (16 bits) beside its colour between
// the layers of a frame; rails deeper than kPackedDepthRatio keep a float key per texel as well.
class ComputeInterpolator {
 public:
  explicit ComputeInterpolator(ProgramCache& programs) : programs_(programs) {
    glBindBuffer(GL_SHADER_STORAGE_BUFFER, counters_.id());
    glBufferData(GL_SHADER_STORAGE_BUFFER, kCounterBytes, nullptr, GL_DYNAMIC_READ);
    glBindBuffer(GL_SHADER_STORAGE_BUFFER, 0);
  }

  // With resolve shading (epipolar/ResolveShading.h) the layers are interpolated into its
  // attribute lines and level of detail instead of the volume's colour.
  void beginFrame(FrameInputs& in, const ResolveShading::Targets& resolve = {}) {
    const std::uint64_t texels = in.volume.texels();
    const RailParams& params = in.rail.params();
    // The 16-bit key resolves 1/z to (1 - keyLow) / 65534 of 1/near: at the far plane a depth
    // step of (far / near) / 65534 relative. Up to kPackedDepthRatio that is at most 2.4e-4,
    // a quarter of the smallest depth bias (1e-3); deeper rails keep a float key per texel.
    wideKeys_ = params.farPlane > kPackedDepthRatio * params.nearPlane;
    keyLow_ = params.nearPlane / (2.0 * params.farPlane);  // near / (z + bias), bias <= z
    ensureImageBuffer(keys_, keysView_, keyTexels_, wideKeys_ ? texels : 0, 4, GL_R32F);
    // Per source pixel of a layer, what the pixel loop reads of it: its colour as four floats, or
    // resolve shading's attributes (an image: one gather; a shared-memory load is a loop over
    // lanes on llvmpipe).
    resolve_ = resolve;
    if (rowTexelFormat() != rowTexelFormat_) rowTexelCount_ = 0;  // reallocated with a view in the format
    rowTexelFormat_ = rowTexelFormat();
    ensureImageBuffer(rowTexels_, rowTexelsView_, rowTexelCount_,
                      static_cast<std::uint64_t>(in.options.width) * in.options.height, 16, rowTexelFormat_);
    // The lines' image view follows the volume's buffer, which may have been reallocated.
    linesView_ = gl::makeBufferTexture(in.volume.colorLines(), GL_RGBA16UI);
    // Empty texels: key 0 (nothing), colour 0, depth +inf.
    auto clear = [](const gl::Buffer& b, GLuint pattern) {
      glBindBuffer(GL_SHADER_STORAGE_BUFFER, b.id());
      glClearBufferData(GL_SHADER_STORAGE_BUFFER, GL_R32UI, GL_RED_INTEGER, GL_UNSIGNED_INT, &pattern);
    };
    if (wideKeys_) clear(keys_, 0);
    clear(counters_, 0);
    counted_ = {};
    if (!resolve.attributes) clear(in.volume.colorLines(), 0);  // resolve writes every texel
    if (in.volume.hasDepth()) clear(in.volume.depthLines(), 0x7F800000u);
    glBindBuffer(GL_SHADER_STORAGE_BUFFER, 0);
    in.memory["epipolar_visibility"] = keyTexels_ * 4;
    in.memory["epipolar_row_texels"] = rowTexelCount_ * 16;
    lineWords_ = in.caps.softwareLanes > 0 && in.caps.int64 && !envOff("EPIVOL_LINE_WORDS");
    quadTexels_ = in.caps.softwareLanes > 0 && !envOff("EPIVOL_QUAD_TEXELS");
    // Invocations own view lines: on a GPU as many as the views, in whole groups of 8, at most
    // 64. On llvmpipe one SIMD group (8 lanes at 256 bits), each lane taking every 8th view: a
    // workgroup's groups run one after another there, and every group runs every loop of the
    // segment's capture, ordering and held test at least once (masked where it has no work),
    // while only the first has blocks to capture. The main job's stage 195 -> 163 ms
    // (docs/BENCHMARKS.md (r)); views are the same (each view is still one lane's, in quad order).
    // EPIVOL_COMPUTE_LANES overrides the lanes (0: as on a GPU), for tests and measurements.
    int lanes = in.caps.softwareLanes;
    if (const char* env = std::getenv("EPIVOL_COMPUTE_LANES")) lanes = std::atoi(env);
    local_ = lanes > 0 ? std::clamp(lanes, 4, 64) : std::min(64, std::max(8, (in.rail.views() + 7) / 8 * 8));
    segment_ = segmentFor(in.options, quadTexels_, local_);
    // On llvmpipe a workgroup of exactly its SIMD width runs in lockstep, so its barriers order
    // nothing that the instruction stream does not (interpolate.comp.glsl's groupBarrier), and
    // each one costs a coroutine switch there: without them the stage -8 to -15 % (the cube -15 %,
    // DamagedHelmet -9 to -10 %, the main job -11 %; docs/BENCHMARKS.md (am)), the views the same
    // to the bit. More lanes than that (EPIVOL_COMPUTE_LANES) run as several groups in turn and
    // keep them; EPIVOL_LOCKSTEP=0 keeps them too, for tests.
    lockstep_ = in.caps.softwareLanes > 0 && local_ == in.caps.softwareLanes && !envOff("EPIVOL_LOCKSTEP");
    in.counters["epipolar_lockstep"] = lockstep_ ? 1 : 0;
    slots_ = quadTexels_ ? quadSlots(in.caps.softwareThreads) : 0;
    if (quadTexels_) ensureImageBuffer(quads_, quadsView_, quadTexelCount_, slotBytes(slots_, segment_) / 16, 16, GL_RGBA32UI);
    if (quadTexelCount_ > 0) in.memory["epipolar_quads"] = quadTexelCount_ * 16;  // kept when switched off
    in.counters["epipolar_wide_keys"] = wideKeys_ ? 1 : 0;
    in.counters["epipolar_line_words"] = lineWords_ ? 1 : 0;
    in.counters["epipolar_quad_texels"] = quadTexels_ ? 1 : 0;
    in.counters["epipolar_held_asked"] = 0;
    in.counters["epipolar_loop_redraws"] = 0;
    in.counters["epipolar_dispatches"] = 0;
    in.counters["epipolar_row_list"] = 0;  // 1 where a layer's rows were listed (listRows)
    in.counters["epipolar_loop_checked"] = in.caps.softwareLanes > 0 ? 1 : 0;  // llvmpipe's loop limit
    if (texels != chunkedTexels_) {
      viewChunks_ = 1;
      rowsPerGroup_ = kRowsPerGroup;
      splitLayers_ = false;
    }
    chunkedTexels_ = texels;
  }

  // The first of a source's layers that interpolate() can draw with the layers after it in one
  // dispatch, where they lie in arrays: 1 where the first layer's dispatch records the front
  // that the deeper ones test (FRONT_JOINS), else 0. On llvmpipe a dispatch costs 40-140 us
  // before its first workgroup (PineTree's ten a frame); EPIVOL_LAYER_ARRAYS=0 draws each layer
  // in its own (the views are the same to the bit).
  int mergedFrom(const FrameInputs& in, size_t source, const std::vector<DepthLayers>& kept) const {
    if (envOff("EPIVOL_LAYER_ARRAYS")) return std::numeric_limits<int>::max();
    return frontOf(in, source, kept).depth ? 1 : 0;
  }

  // Layer `layer` of source `source` of `sources`, and with `count` > 1 the source's next
  // count - 1 layers after it, in one dispatch (from their arrays, layer.arrays: each
  // workgroup draws its rows' layers in order, as dispatches layer by layer would). `kept[o]`,
  // where given, are source o's depth layers: the dispatch towards neighbour o then adds what o
  // does not hold by asking them (OTHER_DEPTH) rather than estimating it from this layer.
  void interpolate(FrameInputs& in, const std::vector<SourceCamera>& sources, size_t source,
                   const LayerTextures& layer, const std::vector<DepthLayers>& kept = {}, int count = 1) {
    const bool arrays = count > 1;
    if (arrays && !(layer.arrays.depth && layer.rowLayers))
      throw Error("the compute interpolator draws several layers at once only from arrays with row counts",
                  ErrorKind::Failure);
    const SourceCamera& cam = sources[source];
    const CameraRail& rail = in.rail;
    const bool piecewise = in.options.specular && in.options.specularMode == SpecularMode::Piecewise;
    std::vector<std::string> defines = {"COMPUTE", "LOCAL_SIZE " + std::to_string(local_),
                                        "SEGMENT " + std::to_string(segment_)};
    if (in.options.specular) defines.push_back("SPECULAR");
    if (piecewise) {
      defines.push_back("SPEC_PIECEWISE");
      defines.push_back("SPEC_SPLITS " + std::to_string(in.options.specularSplits));
    }
    if (in.volume.hasDepth()) defines.push_back("DEPTH_OUT");
    if (arrays) defines.push_back("LAYER_ARRAYS");
    if (in.options.coverage == Coverage::Extent) defines.push_back("COVERAGE_EXTENT");
    if (wideKeys_) defines.push_back("WIDE_KEYS");
    if (lineWords_) defines.push_back("LINE_WORDS");
    if (quadTexels_) defines.push_back("QUAD_TEXELS");
    if (lockstep_) defines.push_back("LOCKSTEP");
    if (!envOff("EPIVOL_LACKING_TRIM")) defines.push_back("LACKING_TRIM");
    // An isolated sample as one quad (interpolate.comp.glsl's buildQuads); EPIVOL_ISOLATED_QUADS=0
    // draws its two halves apart, for tests.
    if (envOff("EPIVOL_ISOLATED_QUADS")) defines.push_back("ISOLATED_HALVES");
    // Tests only: each view of a workgroup takes this many more loop iterations, so that a small
    // frame runs out of llvmpipe's (interpolate.comp.glsl's main).
    if (const char* burn = std::getenv("EPIVOL_COMPUTE_LOOP_BURN")) defines.push_back("LOOP_BURN " + std::to_string(std::atoi(burn)));
    if (resolve_.attributes) {
      defines.push_back("RESOLVE");
      defines.push_back("NDL_BITS " + std::to_string(resolve_.ndlBits));
    }
    // Where this source's own depth layers are at hand (dual, single pass: `kept`), its first
    // layer's dispatch records which of its pixels are joined (FRONT_JOINS). Each deeper quad
    // behind that front then carries the front's run end and depth (FRONT_CULL), and each view
    // draws only the part of its span the front does not prove hidden: the depth tests left out
    // are ones it would lose. Not with coverage extent: a joined sample of the front may cover
    // part of its pixel only.
    const DepthLayers front = frontOf(in, source, kept);
    if (front.depth) {
      defines.push_back(layer.index == 0 ? "FRONT_JOINS" : "FRONT_CULL");
      // The quads behind the front ranked by reach, so that a view stops at the first it finds
      // hidden whole (interpolate.comp.glsl, FRONT_RANKED); EPIVOL_FRONT_ORDER=0 leaves them in
      // capture order (the views are the same).
      if (layer.index != 0 && envOff("EPIVOL_FRONT_ORDER")) defines.push_back("FRONT_RANKED 0");
      const std::uint64_t blocks = (in.options.width + contract::kComputeRunLimit - 1) / contract::kComputeRunLimit;
      const std::uint64_t words = sources.size() * static_cast<std::uint64_t>(in.options.height) * blocks;
      if (words > joinTexels_) ensureImageBuffer(joins_, joinsView_, joinTexels_, words, 4, GL_R32UI);
      in.memory["epipolar_front_joins"] = joinTexels_ * 4;
    }
    listRows(in, layer);
    if (rowsListed_ && rows_.empty()) {  // no row of this layer has a sample
      in.timer.mark("interpolation");
      return;
    }
    // Per neighbouring source, the views between the two: those this source is nearest to, and
    // the rest, where the neighbour is nearer and this one adds only what it may lack.
    bool asked = false;
    for (const ServedViews& served : servedViews(sources, source, rail)) {
      const DepthLayers other = served.hasOther && served.other < kept.size() ? kept[served.other] : DepthLayers{};
      std::vector<std::string> variant = defines;
      if (other.depth) variant.push_back("OTHER_DEPTH");
      const auto& prog = programs_.get({{{GL_COMPUTE_SHADER, "interpolate.comp.glsl"}}, variant});
      prog.use();
      if (other.depth) {
        glActiveTexture(GL_TEXTURE0 + contract::kOtherDepth);
        glBindTexture(GL_TEXTURE_2D_ARRAY, other.depth->id());
        glActiveTexture(GL_TEXTURE0 + contract::kOtherNormal);
        glBindTexture(GL_TEXTURE_2D_ARRAY, other.normal->id());
        prog.set("uOtherBase", other.base);
        prog.set("uOtherLayers", other.layers);
        prog.set("uOtherSrcShift", srcShift(rail, sources[served.other]));
        asked = true;
      }
      if (front.depth) {
        if (layer.index > 0) {
          glActiveTexture(GL_TEXTURE0 + contract::kFrontDepth);
          glBindTexture(GL_TEXTURE_2D_ARRAY, front.depth->id());
          glActiveTexture(GL_TEXTURE0);
          prog.set("uFrontLayer", front.base);
          prog.set("uFrontMargin", kFrontMarginPixels);
        }
        prog.set("uJoinBase", static_cast<int>(source) * in.options.height);
        glBindImageTexture(contract::kImageJoins, joinsView_.id(), 0, GL_FALSE, 0, GL_READ_WRITE, GL_R32UI);
      }
      // The layers in one dispatch, or where a row of them ran out of llvmpipe's loop iterations
      // even with a row a workgroup, one dispatch a layer (kept for the frames after), whose
      // views may then be split into chunks.
      if (arrays && !splitLayers_) {
        if (dispatch(in, prog, sources.size(), cam, layer, served, layer.index, count)) continue;
        splitLayers_ = true;
        ++in.counters["epipolar_loop_redraws"];
        spdlog::debug("compute interpolator: rows of several layers out of loop iterations, a layer a dispatch");
      }
      for (int k = 0; k < count; ++k)
        if (!dispatch(in, prog, sources.size(), cam, layer, served, layer.index + k, arrays ? 1 : 0))
          throw Error("the compute interpolator's rows of " + std::to_string(in.options.width) +
                          " pixels exceed llvmpipe's loop limit (LP_MAX_TGSI_LOOP_ITERATIONS, 65535) even with " +
                          std::to_string(local_) + " views and one layer a workgroup; use --interpolator geometry or a narrower view",
                      ErrorKind::TooLarge);
    }
    in.counters["epipolar_layers_split"] = splitLayers_ ? 1 : 0;
    // 1 when the sources asked each other's depth layers what they hold (dual, single pass).
    if (asked) in.counters["epipolar_held_asked"] = 1;
    in.counters["epipolar_view_chunks"] = viewChunks_;
    in.counters["epipolar_rows_per_group"] = rowsListed_ ? rowsPerGroup_ : 1;
    if (rowsListed_) in.counters["epipolar_row_list"] = 1;
    in.timer.mark("interpolation");
  }

 private:
  // On llvmpipe a workgroup costs about a microsecond even where it only finds its row empty in
  // this layer (DamagedHelmet's eight dispatches of 256 rows: 2.6 of its 15 ms, most of it in the
  // deeper layers, where a few dozen rows have a sample): where the acquisition counted each
  // row's layers (single pass), they are read back once per source and only the rows where this
  // layer has a sample are dispatched (rows_, uploaded to rowList_). On a GPU a skipped row
  // costs next to nothing and the counts stay where they are.
  // The rows, all of them where none were counted (peeling), are dealt to llvmpipe's threads
  // (gl::dealtToThreads): it gives each thread a contiguous share of the workgroups, and a
  // scene's rows cost what its silhouette holds there. In order, one thread drew DamagedHelmet's
  // dense half while the other waited (7 % of the stage; the views are the same to the bit).
  void listRows(FrameInputs& in, const LayerTextures& layer) {
    rowsListed_ = in.caps.softwareLanes > 0 && !envOff("EPIVOL_ROW_LIST");
    if (!rowsListed_) return;
    const int h = in.options.height;
    rows_.clear();
    if (layer.rowLayers) {
      // A source's layers come in order from 0: its counts are read with its first.
      if (layer.index == 0 || layer.row0 != rowCountsBase_) {
        rowCounts_.resize(static_cast<size_t>(h));
        glBindBuffer(GL_SHADER_STORAGE_BUFFER, layer.rowLayers->id());
        glGetBufferSubData(GL_SHADER_STORAGE_BUFFER, static_cast<GLintptr>(layer.row0) * 4, h * 4, rowCounts_.data());
        rowCountsBase_ = layer.row0;
      }
      for (int y = 0; y < h; ++y)
        if (rowCounts_[static_cast<size_t>(y)] > static_cast<GLuint>(layer.index)) rows_.push_back(static_cast<GLuint>(y));
    } else {
      for (int y = 0; y < h; ++y) rows_.push_back(static_cast<GLuint>(y));
    }
    rows_ = gl::dealtToThreads(rows_, in.caps.softwareThreads);
    if (rows_.empty()) return;
    if (rowList_.id() == 0 || rowListTexels_ < static_cast<std::uint64_t>(h)) {
      rowList_ = gl::Buffer{};
      rowListTexels_ = static_cast<std::uint64_t>(h);
      glBindBuffer(GL_SHADER_STORAGE_BUFFER, rowList_.id());
      glBufferData(GL_SHADER_STORAGE_BUFFER, h * 4, nullptr, GL_DYNAMIC_DRAW);
    }
    glBindBuffer(GL_SHADER_STORAGE_BUFFER, rowList_.id());
    glBufferSubData(GL_SHADER_STORAGE_BUFFER, 0, static_cast<GLsizeiptr>(rows_.size() * 4), rows_.data());
    glBindBuffer(GL_SHADER_STORAGE_BUFFER, 0);
  }

  // Whether deeper layers are drawn only where the source's first layer does not hide them
  // (interpolate(): FRONT_JOINS, FRONT_CULL): only with EPIVOL_FRONT_CULL=1 since 2026-12-25.
  // The views are the same either way, and the test now costs more than it saves on the real
  // scenes: the stage without it, medians of interleaved runs, DamagedHelmet 64 x 256x256 -10 %,
  // 32 x 320x240 -12 %, 32 x 256x256 -6 %, the bunny -9 %, PineTree with point coverage -17 %;
  // the atrium's rails +0.6 % (main job), +3 % (atrium@2), -2 % (atrium@3) (docs/BENCHMARKS.md
  // (al)). When it was added (4ee9686) it took the main job's stage 7-8 % faster, before the
  // loops were tested at their end and the rows listed.
  static bool frontCull(const FrameInputs& in) {
    return envOn("EPIVOL_FRONT_CULL") && in.options.coverage == Coverage::Point;
  }
  // The kept layers of `source` whose first is the front of its deeper ones: none without the
  // front test, or where the source has one layer (its joins would have no reader).
  static DepthLayers frontOf(const FrameInputs& in, size_t source, const std::vector<DepthLayers>& kept) {
    return source < kept.size() && frontCull(in) && kept[source].layers > 1 ? kept[source] : DepthLayers{};
  }

  // Draws layers first .. first + count - 1 from the arrays (count 0: `layer` alone, from its
  // textures). Returns false where a workgroup ran out of llvmpipe's loop iterations even with a
  // row a workgroup and, for one layer, the views in the most chunks (the volume then holds part
  // of the layers: drawing them again changes nothing it drew).
  bool dispatch(FrameInputs& in, const gl::Program& prog, size_t sourceCount, const SourceCamera& cam,
                const LayerTextures& layer, const ServedViews& served, int first, int count) {
    const CameraRail& rail = in.rail;
    const int n = rail.views();
    in.setShading(prog);
    const double step = n > 1 ? rail.offset(1) - rail.offset(0) : 0.0;
    const double b0 = rail.offset(0);
    const double reach = std::max(std::abs(b0 - step - cam.offset), std::abs(b0 + n * step - cam.offset));
    setEpipolarRail(prog, in, cam);
    prog.set("uRunLimit", in.options.coalesce ? contract::kComputeRunLimit : 1);
    prog.set("uInvFocus", static_cast<float>(rail.params().focus ? 1.0 / *rail.params().focus : 0.0));
    prog.set("uSrcOffset", static_cast<float>(cam.offset));
    prog.set("uViewOffset0", static_cast<float>(b0));
    prog.set("uBias", 1e-3f);
    prog.set("uBiasNorm", static_cast<float>(reach > 0 ? 1.0 / reach : 0.0));
    prog.set("uNear", static_cast<float>(rail.params().nearPlane));
    prog.set("uWiden", 0.05f);
    prog.set("uEdgeBias", sourceCount > 1 ? kEdgeBias : 0.0f);
    prog.set("uSpecularOn", in.options.specular ? 1 : 0);
    prog.set("uKeyLow", static_cast<float>(keyLow_));
    bindLayer(layer, count > 0);
    if (count > 0) {
      prog.set("uLayerLast", first + count - 1);
      prog.set("uLayerSlice0", layer.slice0);
    }
    glBindBufferBase(GL_SHADER_STORAGE_BUFFER, contract::kCounters, counters_.id());
    // Without row counts the binding is the counters (never read then).
    glBindBufferBase(GL_SHADER_STORAGE_BUFFER, contract::kRowLayers,
                     layer.rowLayers ? layer.rowLayers->id() : counters_.id());
    // Listed rows all have a sample in this layer: the shader's own test would only repeat it.
    prog.set("uRowSkip", layer.rowLayers && !rowsListed_ ? 1 : 0);
    prog.set("uRowListed", rowsListed_ ? 1 : 0);
    glBindBufferBase(GL_SHADER_STORAGE_BUFFER, contract::kRowList, rowsListed_ ? rowList_.id() : counters_.id());
    prog.set("uRowBase", layer.row0);
    prog.set("uLayerIndex", first);
    const gl::Texture& target = resolve_.attributes ? *resolve_.attributes : linesView_;
    glBindImageTexture(contract::kImageLines, target.id(), 0, GL_FALSE, 0, GL_READ_WRITE, GL_RGBA16UI);
    if (lineWords_) {
      glBindBufferBase(GL_SHADER_STORAGE_BUFFER, contract::kLineWords,
                       resolve_.attributes ? resolve_.buffer->id() : in.volume.colorLines().id());
      glBindBufferBase(GL_SHADER_STORAGE_BUFFER, contract::kRowWords, rowTexels_.id());
    }
    glBindImageTexture(contract::kImageRowTexels, rowTexelsView_.id(), 0, GL_FALSE, 0, GL_READ_WRITE,
                       rowTexelFormat());
    if (wideKeys_)
      glBindImageTexture(contract::kImageKeys, keysView_.id(), 0, GL_FALSE, 0, GL_READ_WRITE, GL_R32F);
    if (in.volume.hasDepth())
      glBindBufferBase(GL_SHADER_STORAGE_BUFFER, contract::kLineDepth, in.volume.depthLines().id());
    const double other = served.hasOther ? served.otherOffset : cam.offset;
    prog.set("uTouchFirst", served.touchFirst);
    prog.set("uTouchLast", served.touchLast);
    prog.set("uOtherView", served.otherView);
    prog.set("uPrimaryFirst", served.first);
    prog.set("uPrimaryLast", served.last);
    prog.set("uHasOther", served.hasOther ? 1 : 0);
    prog.set("uOtherOffset", static_cast<float>(other - cam.offset));
    prog.set("uOtherShift", static_cast<float>(0.5 * in.options.width * rail.p00() * (cam.offset - other)));
    if (quadTexels_) {
      glBindImageTexture(contract::kImageQuads, quadsView_.id(), 0, GL_FALSE, 0, GL_READ_WRITE, GL_RGBA32UI);
      if (lineWords_) glBindBufferBase(GL_SHADER_STORAGE_BUFFER, contract::kQuadWords, quads_.id());
      prog.set("uSlots", slots_);
    }
    prog.set("uTwo", 2);
    // A workgroup a chunk of views of a row, on llvmpipe of rowsPerGroup_ listed rows in turn. There
    // a workgroup whose loops ran out of iterations (interpolate.comp.glsl's main) is drawn again
    // with a row a workgroup, then with its views in twice the chunks: drawing a quad again changes
    // nothing, each view's texels being its own invocation's, in quad order.
    const int groupsOfViews = (served.touchLast - served.touchFirst + local_) / local_;
    for (;;) {
      prog.set("uViewChunks", viewChunks_);
      const int rows = rowsListed_ ? static_cast<int>(rows_.size()) : in.options.height;
      const int perGroup = rowsListed_ ? rowsPerGroup_ : 1;
      prog.set("uRows", rows);
      prog.set("uRowsPerGroup", perGroup);
      glDispatchCompute(static_cast<GLuint>((rows + perGroup - 1) / perGroup), static_cast<GLuint>(viewChunks_), 1);
      ++in.counters["epipolar_dispatches"];
      // The next layer reads the same lines as images, the output pass as a storage buffer.
      glMemoryBarrier(GL_SHADER_IMAGE_ACCESS_BARRIER_BIT | GL_SHADER_STORAGE_BARRIER_BIT |
                      GL_BUFFER_UPDATE_BARRIER_BIT);
      if (in.caps.softwareLanes == 0) return true;  // only llvmpipe limits loops
      std::array<GLuint, kCounts> now{};
      glBindBuffer(GL_SHADER_STORAGE_BUFFER, counters_.id());
      glGetBufferSubData(GL_SHADER_STORAGE_BUFFER, 0, sizeof now, now.data());
      const GLuint limited = now[kLoopLimited];
      if (limited == 0) {
        counted_ = now;
        glBindBuffer(GL_SHADER_STORAGE_BUFFER, 0);
        return true;
      }
      // Every row is drawn again: the counts as they were before this dispatch.
      glBufferSubData(GL_SHADER_STORAGE_BUFFER, 0, sizeof counted_, counted_.data());
      glBindBuffer(GL_SHADER_STORAGE_BUFFER, 0);
      if (perGroup > 1) {
        rowsPerGroup_ = 1;
        ++in.counters["epipolar_loop_redraws"];
        spdlog::debug("compute interpolator: {} workgroups out of loop iterations, a row each", limited);
        continue;
      }
      // Several layers a workgroup are not split into chunks of views: a row's chunks would load
      // different layers into the same row texels at once. The caller draws a layer a dispatch.
      if (count > 1 || viewChunks_ >= groupsOfViews) {
        glBindBuffer(GL_SHADER_STORAGE_BUFFER, 0);
        return false;
      }
      viewChunks_ = std::min(2 * viewChunks_, groupsOfViews);
      ++in.counters["epipolar_loop_redraws"];
      spdlog::debug("compute interpolator: {} rows out of loop iterations, views in {} chunks", limited, viewChunks_);
    }
  }

 public:
  // The quad slots' bytes on llvmpipe running on `threads` threads (estimateFrame; none on a GPU,
  // threads 0), at most what beginFrame allocates.
  static std::uint64_t quadSlotBytes(const RenderOptions& o, int threads) {
    return threads > 0 ? slotBytes(quadSlots(threads), segmentFor(o, true, kMaxSoftwareLanes)) : 0;
  }

  // The volume's colour lines as an RGBA16UI image (what resolve shading writes).
  const gl::Texture& linesView() const { return linesView_; }

  // Read once per frame, after the last layer: records captured (active pixels), with two or
  // more sources the quads built and those added to a neighbour's views, and the source rows
  // interpolated over all dispatches (rows without a sample in their layer are skipped), and
  // the deeper layers' quads that lie behind their source's first layer (FRONT_CULL: drawn only
  // where that does not prove them hidden).
  struct Counts {
    std::uint64_t activePixels = 0, quads = 0, lackingQuads = 0, rows = 0, frontQuads = 0, lackingTrimmed = 0;
  };
  Counts counts() const {
    GLuint v[kCounts] = {};
    glBindBuffer(GL_SHADER_STORAGE_BUFFER, counters_.id());
    glGetBufferSubData(GL_SHADER_STORAGE_BUFFER, 0, sizeof v, v);
    glBindBuffer(GL_SHADER_STORAGE_BUFFER, 0);
    return {v[0], v[1], v[2], v[3], v[4], v[5]};
  }

 private:
  // Quad slots on llvmpipe: one for each workgroup running (interpolate.comp.glsl's main takes
  // the first free one), and llvmpipe runs one a thread at a time. Twice its threads, so that a
  // workgroup finds one free at its first or second try. 48 KiB each at segments of 256, 96 at
  // 512.
  static constexpr int kSlotsPerThread = 2;
  static constexpr int kMaxSlots = 2 * 16;  // llvmpipe's LP_MAX_THREADS is 16
  static int quadSlots(int threads) { return std::clamp(kSlotsPerThread * threads, kSlotsPerThread, kMaxSlots); }
  // Counters of interpolate.comp.glsl: kCounts counts, then a lock word a quad slot.
  static constexpr int kCounts = 7, kLoopLimited = 6;
  static constexpr GLsizeiptr kCounterBytes = (kCounts + kMaxSlots) * 4;
  // A slot holds three times the quads a segment may make (two at most a pixel: captured, in
  // order, lacking), two texels of 16 bytes a quad (kSlotTexels of interpolate.comp.glsl).
  static std::uint64_t slotBytes(int slots, int segment) {
    return static_cast<std::uint64_t>(slots) * 3 * (2 * static_cast<std::uint64_t>(segment)) * 2 * 16;
  }
  // Source pixels whose quads a workgroup holds at once. In shared memory (a GPU) the segment of
  // 256 takes about 27 KiB (28 with resolve shading); GL 4.3's minimum, and llvmpipe's, is 32
  // KiB. With the quads in a slot (llvmpipe) shared memory keeps only the samples, so rows up to
  // kWideSegment wide take one segment: one capture, ordering and view loop a row rather than
  // two (the wide-angle atrium@2 rail, 400 wide, BENCHMARKS (ac)), where each lane's sample mask
  // (96 bits, interpolate.comp.glsl) holds its share. Piecewise specular keeps splits + 2 half
  // lobes and a colour per sample beside it (5 KiB at 4 splits), so it halves the segment of
  // 256 (about 15 KiB freed; 32 splits then take 9.9 KiB).
  static constexpr int kSegment = 256;
  static constexpr int kWideSegment = 512;
  static constexpr int kMaxSoftwareLanes = 64;
  static int segmentFor(const RenderOptions& o, bool quadTexels, int local) {
    const bool piecewise = o.specular && o.specularMode == SpecularMode::Piecewise;
    if (piecewise) return kSegment / 2;
    const bool wide = quadTexels && o.width > kSegment && (kWideSegment + 3 + local - 1) / local <= 96;
    return wide ? kWideSegment : kSegment;
  }
  // A storage buffer of `texels` texels of `texelBytes` with its texture-buffer view in
  // `format`, reallocated when the count changes (`have`); none for 0 texels.
  static void ensureImageBuffer(gl::Buffer& buffer, gl::Texture& view, std::uint64_t& have,
                                std::uint64_t texels, std::uint64_t texelBytes, GLenum format) {
    if (texels == have) return;
    have = texels;
    buffer = gl::Buffer{gl::NoCreate};
    view = gl::Texture{gl::NoCreate};
    if (texels == 0) return;
    buffer = gl::Buffer{};
    glBindBuffer(GL_SHADER_STORAGE_BUFFER, buffer.id());
    glBufferData(GL_SHADER_STORAGE_BUFFER, static_cast<GLsizeiptr>(texels * texelBytes), nullptr, GL_DYNAMIC_COPY);
    glBindBuffer(GL_SHADER_STORAGE_BUFFER, 0);
    view = gl::makeBufferTexture(buffer, format);
  }
  // The row texels' format: colour as floats, or resolve shading's attributes.
  GLenum rowTexelFormat() const { return resolve_.attributes ? GL_RGBA32UI : GL_RGBA32F; }
  // Where two sources overlap, a lone side (a silhouette, splatted half a pixel past its sample)
  // lies this fraction of its depth farther at the farthest view, so that the other source's
  // sample of what is behind it wins near that source (the geometry path's edge bias, 1.0 there).
  // Until 2026-12-25 the shader divided the whole bias by the rail's reach as well, so it followed
  // the scene's units: 0.48 on the atrium's rails (2 units wide), 0.06 on PineTree's, 0.875 on
  // the GL tests' (1 unit), clamped at 1 on DamagedHelmet's. Measured (docs/BENCHMARKS.md (ak)):
  // over 19 rails of 9 scenes 0.35-0.5 did best (+0.04-0.09 dB mean), 0.625 -0.21 and 1.0 -0.66,
  // while the thin geometry of tests/gl/coverage_GLTest.cpp wants more: its louvres' middle
  // views give 44.75 dB at 0.5, 46.04 at 0.625 and 46.67 at 0.875 (Coverage.CreasesEndLoneSides
  // asks 45), its boxes 37.24, 37.97 and 40.11. 0.625 is the least that keeps the louvres.
  static constexpr float kEdgeBias = 0.625f;
  static constexpr double kPackedDepthRatio = 16.0;  // far / near up to which keys fit 16 bits
  // Pixels every point of a deeper sample's quads lies within (they reach the neighbouring
  // pixel centres, a lone side half a pixel and uWiden; a coalesced run of the front deviates
  // from its samples by a quarter pixel of disparity): the front must reach this far past the
  // ray's crossing (VisibilityEstimation's margin and the run's tolerance).
  static constexpr float kFrontMarginPixels = 1.75f;
  ProgramCache& programs_;
  gl::Buffer keys_{gl::NoCreate}, counters_, rowTexels_{gl::NoCreate}, joins_{gl::NoCreate};
  gl::Texture keysView_{gl::NoCreate}, linesView_{gl::NoCreate}, rowTexelsView_{gl::NoCreate}, joinsView_{gl::NoCreate};
  std::uint64_t keyTexels_ = 0, rowTexelCount_ = 0, joinTexels_ = 0;
  GLenum rowTexelFormat_ = 0;
  ResolveShading::Targets resolve_;
  bool wideKeys_ = false;
  // On llvmpipe, with 64-bit integers, the pixel loop stores a texel as one 64-bit word (one
  // loop over the lanes, where an image store of four 16-bit words is two), the segment its row
  // texels as two, and the colour is rounded to halves in fewer instructions than packHalf2x16
  // (LINE_WORDS): the main job's stage about -20 %, the views the same to the bit. On a GPU
  // nothing changes.
  bool lineWords_ = false;
  // On llvmpipe the segment's quads are kept in a storage buffer and read through an image
  // (QUAD_TEXELS, interpolate.comp.glsl; docs/BENCHMARKS.md (ab)), the views the same to the
  // bit. A GPU keeps them in shared memory, where a load the whole workgroup makes is one.
  bool quadTexels_ = false;
  // On llvmpipe, with a workgroup of its SIMD width: no control barriers (beginFrame).
  bool lockstep_ = false;
  gl::Buffer quads_{gl::NoCreate};
  gl::Texture quadsView_{gl::NoCreate};
  std::uint64_t quadTexelCount_ = 0;
  int local_ = 8, segment_ = kSegment, slots_ = 0;  // invocations, segment and quad slots of this frame
  // Chunks of views a row's workgroups take: 1 until a row runs out of llvmpipe's loop
  // iterations; kept for the frames after (of the same size: beginFrame).
  int viewChunks_ = 1;
  // Whether a source's layers are drawn one dispatch each, where a row of them all ran out of
  // llvmpipe's loop iterations in the most chunks of views (interpolate()); kept likewise.
  bool splitLayers_ = false;
  // Listed rows a workgroup draws in turn (llvmpipe): a workgroup costs about 2 us of a thread
  // before its first instruction there, and a dispatch of DamagedHelmet's front layer has 142
  // rows. A few, so that the loops of most rows fit llvmpipe's limit together.
  static constexpr int kRowsPerGroup = 4;
  int rowsPerGroup_ = kRowsPerGroup;
  std::uint64_t chunkedTexels_ = 0;  // the frame size viewChunks_ was found for
  std::array<GLuint, kCounts> counted_{};  // the counters after the last dispatch (llvmpipe)
  // listRows: this layer's rows, the source's row counts read back, and the buffer they go to.
  bool rowsListed_ = false;
  std::vector<GLuint> rows_, rowCounts_;
  int rowCountsBase_ = -1;
  gl::Buffer rowList_{gl::NoCreate};
  std::uint64_t rowListTexels_ = 0;
  double keyLow_ = 0.0;
};

}  // namespace epivol
