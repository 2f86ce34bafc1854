# ustir_warnings: an interface target every ustir target links PRIVATE.
# (-Wnull-dereference is left out: at -O3 GCC 12 raises it inside inlined
# libstdc++ and gRPC headers, e.g. <streambuf> and call_op_set.h, not in
# our code.)
add_library(ustir_warnings INTERFACE)
add_library(ustir::warnings ALIAS ustir_warnings)
target_compile_options(ustir_warnings INTERFACE
  -Wall -Wextra -Wpedantic -Wshadow -Wnon-virtual-dtor -Wcast-align
  -Woverloaded-virtual -Wdouble-promotion -Wformat=2
  -Wimplicit-fallthrough -Wswitch-enum
  $<$<BOOL:${USTIR_WERROR}>:-Werror>
  # GCC 12 at -O2/-O3 reports -Wrestrict inside libstdc++'s own
  # std::string::assign (GCC bug 105651, a false positive fixed in GCC 13).
  $<$<AND:$<CXX_COMPILER_ID:GNU>,$<VERSION_LESS:$<CXX_COMPILER_VERSION>,13>>:-Wno-restrict>)

# ustir_sanitizers: address + undefined, when USTIR_SANITIZE is on.
add_library(ustir_sanitizers INTERFACE)
add_library(ustir::sanitizers ALIAS ustir_sanitizers)
if(USTIR_SANITIZE)
  target_compile_options(ustir_sanitizers INTERFACE
    -fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer)
  target_link_options(ustir_sanitizers INTERFACE -fsanitize=address,undefined)
endif()
# Debug/CI builds keep USTIR_ASSERT on; Release turns it off (NDEBUG).
