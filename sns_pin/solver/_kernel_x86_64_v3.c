/* The kernel (_kernel.c) built once more, every function of it for x86-64-v3 (AVX2, BMI2, FMA...), as
 * sns_solve_x86_64_v3, sns_warm_x86_64_v3 and sns_inside_x86_64_v3; _kernel.c's entry points call them on a CPU
 * that has the level. With -ffp-contract=off no multiply-add is fused, and no sum is reassociated, so
 * this build gives the portable one's answers to the bit, faster where its loops use the wider vectors
 * (tests/test_kernel_builds.py compares the two). Empty where SNS_X86_64_V3 is 0. */
#include "_kernel.h"

#if SNS_X86_64_V3
#pragma GCC target("arch=x86-64-v3")
#ifndef __AVX2__
#error "the target pragma was not applied: this build would be the portable one again"
#endif
#define SNS_VARIANT
#define SNS_NAME(name) name##_x86_64_v3
#include "_kernel.c"
#endif
