// The primary-ray pass (--primary ray): the G-buffer by closest-hit rays through each pixel
// centre, through the accel mode (primary.comp).
#include <iterator>

#include "pass_gbuffer.hpp"
#include "passes.hpp"
#include "pipelines.hpp"
#include "shaders.hpp"

namespace hvk {

namespace {
class PrimaryPass : public ComputePass {
 public:
    explicit PrimaryPass(const PassSetup& s)
        : ComputePass(spirv(Shader::Primary, s.cfg.accel, s.ctx.info().shader_float64 != 0),
                      {std::begin(kGBufferImages), std::end(kGBufferImages)}, s.cfg.width, s.cfg.height, HVK_LOCAL_SIZE,
                      HVK_LOCAL_SIZE),
          cfg_(s.cfg) {
        dispatch_strided_tiles();
    }
    const char* name() const override { return "primary"; }
    std::vector<Output> outputs() const override { return gbuffer_outputs(0); }
    void create_pipeline(const PassSetup& s, const FrameOutputs&) override {
        pipeline_ = make_compute_pipeline(s.ctx, pipeline_layout, code_,
                                          {{HVK_SPEC_NODE_FETCH, cfg_.bvh_node_fetch},
                                           {HVK_SPEC_INTERSECT, cfg_.intersect},
                                           {HVK_SPEC_TRI_FETCH, cfg_.triangle_fetch}});
    }

 private:
    hvk_config cfg_;
};
}  // namespace

std::unique_ptr<Pass> make_primary_pass(const PassSetup& s) { return std::make_unique<PrimaryPass>(s); }

}  // namespace hvk
