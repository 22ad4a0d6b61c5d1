// Whether this test binary is built with a sanitizer (the ASan/UBSan tree of scripts/test, the
// ThreadSanitizer tree of scripts/tsan). Tests that repeat one code path over many generated
// inputs run a few of them there — the release tree runs them all.
#pragma once

namespace overstep::test {

#if defined(OVERSTEP_SANITIZED)
inline constexpr bool kSanitized = true;
#else
inline constexpr bool kSanitized = false;
#endif

}  // namespace overstep::test
