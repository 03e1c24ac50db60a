# The eval-kit firmware (C11, freestanding, no heap; firmware_stub/evalkit/README.md). Built three
# ways: this library, linked into rig-sim as its kit and into the unit tests with a scripted
# sensor; and cross-compiled for Cortex-M4 by scripts/firmware-m4 (a portability check).
add_library(rig_kitfw STATIC src/kit.c src/kit_parse.c src/kit_out.c)
add_library(rig::kitfw ALIAS rig_kitfw)
target_include_directories(rig_kitfw PUBLIC include ${PROJECT_SOURCE_DIR}/protocols/include)
target_compile_definitions(rig_kitfw PUBLIC KIT_FW_VERSION="${PROJECT_VERSION}")
set_target_properties(rig_kitfw PROPERTIES C_STANDARD 11 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
target_compile_options(rig_kitfw PRIVATE -Wall -Wextra -Wpedantic -Wshadow -Wconversion
                       $<$<BOOL:${RIG_WERROR}>:-Werror>)
