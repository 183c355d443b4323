#pragma once
// `dem bench --vec3-vs-eigen`: the linear spring-dashpot pair-force loop written once over
// dem::Vec3 and once over Eigen::Vector3d, timed interleaved (docs/performance.md).
#include "commands.hpp"

namespace dem {

int bench_vec3_vs_eigen(const BenchRequest& request);

}  // namespace dem
