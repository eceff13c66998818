#pragma once
// The oneDNN CPU engine every oneDNN kernel (float and int8) builds its primitives on.

#include <dnnl.hpp>

namespace ldn::core::nn::detail {

/// One engine for the process, created on first use (start-up, never in run()).
dnnl::engine& onednn_cpu_engine();

}  // namespace ldn::core::nn::detail
