// impact/detail/fp_contract.hpp: the runtime's arithmetic without fused multiply-add contraction,
// whatever the consumer compiles with, and without changing how the consumer's own code compiles.
//
// The lookups must round like the Python reader (every operation on its own, docs/table-format.md),
// and a compiler allowed to contract a * b + c into one FMA (GCC's default on a CPU with FMA,
// -ffp-contract=fast or -march=native) gives answers one float32 ulp apart. Instead of asking
// every consumer for -ffp-contract=off, each impact header wraps its definitions in
// IMPACT_FP_CONTRACT_OFF_BEGIN / IMPACT_FP_CONTRACT_OFF_END: a saved, changed and restored
// floating-point state (GCC: push_options + optimize("fp-contract=off"); clang: float_control
// push + fp contract(off); MSVC contracts only under /fp:fast or /fp:contract, which it turns off).
// Clang ignores the pragma under an explicit -ffp-contract=fast: that one flag a consumer must not
// pass (documented in docs/table-format.md). runtime/tests builds the vector test with -mfma and
// GCC's default contraction to prove the rest.
#pragma once

#if defined(__clang__)
#define IMPACT_FP_CONTRACT_OFF_BEGIN _Pragma("float_control(push)") _Pragma("clang fp contract(off)")
#define IMPACT_FP_CONTRACT_OFF_END _Pragma("float_control(pop)")
#elif defined(__GNUC__)
#define IMPACT_FP_CONTRACT_OFF_BEGIN _Pragma("GCC push_options") _Pragma("GCC optimize(\"fp-contract=off\")")
#define IMPACT_FP_CONTRACT_OFF_END _Pragma("GCC pop_options")
#elif defined(_MSC_VER)
#define IMPACT_FP_CONTRACT_OFF_BEGIN __pragma(float_control(precise, on, push)) __pragma(fp_contract(off))
#define IMPACT_FP_CONTRACT_OFF_END __pragma(float_control(pop))
#else
#define IMPACT_FP_CONTRACT_OFF_BEGIN
#define IMPACT_FP_CONTRACT_OFF_END
#endif
