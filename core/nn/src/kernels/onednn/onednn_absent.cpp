// The oneDNN backend in a build without oneDNN (LDN_WITH_ONEDNN=OFF: Debian ships no oneDNN
// for arm64). Asking for it fails when the engine is created, naming the reason, rather than
// at link time or with a silent fallback that would make backend comparisons meaningless.

#include <stdexcept>

#include "kernels/kernels.hpp"

namespace ldn::core::nn::detail {
namespace {

[[noreturn]] void refuse() {
  throw std::runtime_error(
      "backend 'onednn' is not available: this build has no oneDNN (LDN_WITH_ONEDNN=OFF); use "
      "'native' or 'portable'");
}

}  // namespace

std::unique_ptr<ConvKernel> make_onednn_conv(const ConvSpec&, int, int, int, int, int) { refuse(); }

std::unique_ptr<QConvKernel> make_onednn_qconv(const QConvSpec&, int, int, int, int) { refuse(); }

}  // namespace ldn::core::nn::detail
