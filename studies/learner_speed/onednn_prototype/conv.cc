// Prototype: VALID NHWC/HWIO float32 convolution forward, backward-data and backward-weights through oneDNN,
// as XLA FFI handlers. Primitives are built once per shape and kept.
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <tuple>

#include "oneapi/dnnl/dnnl.hpp"
#include "xla/ffi/api/ffi.h"

namespace ffi = xla::ffi;
using dnnl::memory;
using tag = memory::format_tag;
using dt = memory::data_type;

namespace {

dnnl::engine& Engine() {
  static dnnl::engine engine(dnnl::engine::kind::cpu, 0);
  return engine;
}

// (N, H, W, C, KH, KW, O, stride)
using Key = std::tuple<int64_t, int64_t, int64_t, int64_t, int64_t, int64_t, int64_t, int64_t>;

struct Conv {
  memory::desc src, dst, user_weights;
  dnnl::convolution_forward::primitive_desc fwd_pd;
  dnnl::convolution_backward_data::primitive_desc bwd_data_pd;
  dnnl::convolution_backward_weights::primitive_desc bwd_weights_pd;
  dnnl::convolution_forward fwd;
  dnnl::convolution_backward_data bwd_data;
  dnnl::convolution_backward_weights bwd_weights;
  memory fwd_weights, bwd_data_weights, diff_weights;  // oneDNN's own layouts
  dnnl::reorder to_fwd_weights, to_bwd_data_weights, from_diff_weights;
};

std::mutex mutex;
std::map<Key, std::unique_ptr<Conv>> cache;

Conv& Get(const Key& key) {
  auto found = cache.find(key);
  if (found != cache.end()) return *found->second;
  auto [n, h, w, c, kh, kw, o, s] = key;
  const int64_t oh = (h - kh) / s + 1, ow = (w - kw) / s + 1;
  auto conv = std::make_unique<Conv>();
  auto& e = Engine();
  conv->src = memory::desc({n, c, h, w}, dt::f32, tag::nhwc);
  conv->dst = memory::desc({n, o, oh, ow}, dt::f32, tag::nhwc);
  conv->user_weights = memory::desc({o, c, kh, kw}, dt::f32, tag::hwio);
  memory::desc any_weights({o, c, kh, kw}, dt::f32, tag::any);
  memory::dims strides{s, s}, pad{0, 0};
  dnnl::convolution_forward::desc fwd_desc(dnnl::prop_kind::forward_training, dnnl::algorithm::convolution_direct,
                                           conv->src, any_weights, conv->dst, strides, pad, pad);
  conv->fwd_pd = dnnl::convolution_forward::primitive_desc(fwd_desc, e);
  dnnl::convolution_backward_data::desc data_desc(dnnl::algorithm::convolution_direct, conv->src, any_weights,
                                                  conv->dst, strides, pad, pad);
  conv->bwd_data_pd = dnnl::convolution_backward_data::primitive_desc(data_desc, e, conv->fwd_pd);
  dnnl::convolution_backward_weights::desc weights_desc(dnnl::algorithm::convolution_direct, conv->src, any_weights,
                                                        conv->dst, strides, pad, pad);
  conv->bwd_weights_pd = dnnl::convolution_backward_weights::primitive_desc(weights_desc, e, conv->fwd_pd);
  conv->fwd = dnnl::convolution_forward(conv->fwd_pd);
  conv->bwd_data = dnnl::convolution_backward_data(conv->bwd_data_pd);
  conv->bwd_weights = dnnl::convolution_backward_weights(conv->bwd_weights_pd);
  conv->fwd_weights = memory(conv->fwd_pd.weights_desc(), e);
  conv->bwd_data_weights = memory(conv->bwd_data_pd.weights_desc(), e);
  conv->diff_weights = memory(conv->bwd_weights_pd.diff_weights_desc(), e);
  conv->to_fwd_weights = dnnl::reorder(dnnl::reorder::primitive_desc(e, conv->user_weights, e,
                                                                     conv->fwd_pd.weights_desc()));
  conv->to_bwd_data_weights = dnnl::reorder(dnnl::reorder::primitive_desc(e, conv->user_weights, e,
                                                                          conv->bwd_data_pd.weights_desc()));
  conv->from_diff_weights = dnnl::reorder(dnnl::reorder::primitive_desc(
      e, conv->bwd_weights_pd.diff_weights_desc(), e, conv->user_weights));
  auto& slot = cache[key];
  slot = std::move(conv);
  return *slot;
}

Key MakeKey(ffi::Span<const int64_t> x, ffi::Span<const int64_t> w, int64_t stride) {
  return Key{x[0], x[1], x[2], x[3], w[0], w[1], w[3], stride};
}

ffi::Error Forward(ffi::Buffer<ffi::F32> x, ffi::Buffer<ffi::F32> w, ffi::ResultBuffer<ffi::F32> y, int64_t stride) {
  try {
  std::lock_guard<std::mutex> lock(mutex);
  Conv& conv = Get(MakeKey(x.dimensions(), w.dimensions(), stride));
  auto& e = Engine();
  dnnl::stream stream(e);
  memory user_w(conv.user_weights, e, w.typed_data());
  conv.to_fwd_weights.execute(stream, user_w, conv.fwd_weights);
  memory src(conv.src, e, x.typed_data()), dst(conv.dst, e, y->typed_data());
  conv.fwd.execute(stream, {{DNNL_ARG_SRC, src}, {DNNL_ARG_WEIGHTS, conv.fwd_weights}, {DNNL_ARG_DST, dst}});
  stream.wait();
  return ffi::Error::Success();
  } catch (const dnnl::error& e) {
    return ffi::Error(ffi::ErrorCode::kInternal, std::string("Forward: ") + e.what() + " status " + std::to_string((int)e.status));
  }
}

ffi::Error BackwardData(ffi::Buffer<ffi::F32> dy, ffi::Buffer<ffi::F32> w, ffi::ResultBuffer<ffi::F32> dx,
                        int64_t stride) {
  try {
  std::lock_guard<std::mutex> lock(mutex);
  Conv& conv = Get(MakeKey(dx->dimensions(), w.dimensions(), stride));
  auto& e = Engine();
  dnnl::stream stream(e);
  memory user_w(conv.user_weights, e, w.typed_data());
  conv.to_bwd_data_weights.execute(stream, user_w, conv.bwd_data_weights);
  memory diff_dst(conv.dst, e, dy.typed_data()), diff_src(conv.src, e, dx->typed_data());
  conv.bwd_data.execute(stream, {{DNNL_ARG_DIFF_DST, diff_dst}, {DNNL_ARG_WEIGHTS, conv.bwd_data_weights},
                                 {DNNL_ARG_DIFF_SRC, diff_src}});
  stream.wait();
  return ffi::Error::Success();
  } catch (const dnnl::error& e) {
    return ffi::Error(ffi::ErrorCode::kInternal, std::string("BackwardData: ") + e.what() + " status " + std::to_string((int)e.status));
  }
}

ffi::Error BackwardWeights(ffi::Buffer<ffi::F32> x, ffi::Buffer<ffi::F32> dy, ffi::ResultBuffer<ffi::F32> dw,
                           int64_t stride) {
  try {
  std::lock_guard<std::mutex> lock(mutex);
  Conv& conv = Get(MakeKey(x.dimensions(), dw->dimensions(), stride));
  auto& e = Engine();
  dnnl::stream stream(e);
  memory src(conv.src, e, x.typed_data()), diff_dst(conv.dst, e, dy.typed_data());
  conv.bwd_weights.execute(stream, {{DNNL_ARG_SRC, src}, {DNNL_ARG_DIFF_DST, diff_dst},
                                    {DNNL_ARG_DIFF_WEIGHTS, conv.diff_weights}});
  memory user_dw(conv.user_weights, e, dw->typed_data());
  conv.from_diff_weights.execute(stream, conv.diff_weights, user_dw);
  stream.wait();
  return ffi::Error::Success();
  } catch (const dnnl::error& e) {
    return ffi::Error(ffi::ErrorCode::kInternal, std::string("BackwardWeights: ") + e.what() + " status " + std::to_string((int)e.status));
  }
}

}  // namespace

// Every handler takes two f32 buffers and the stride, and returns one f32 buffer.
static auto Binding() {
  return ffi::Ffi::Bind()
      .Arg<ffi::Buffer<ffi::F32>>()
      .Arg<ffi::Buffer<ffi::F32>>()
      .Ret<ffi::Buffer<ffi::F32>>()
      .Attr<int64_t>("stride");
}

XLA_FFI_DEFINE_HANDLER_SYMBOL(JaxplanConvForward, Forward, Binding());
XLA_FFI_DEFINE_HANDLER_SYMBOL(JaxplanConvBackwardData, BackwardData, Binding());
XLA_FFI_DEFINE_HANDLER_SYMBOL(JaxplanConvBackwardWeights, BackwardWeights, Binding());
