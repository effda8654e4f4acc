#!/bin/bash
# The ISA-specific translation units (kernels/simd_avx2.cpp, simd_avx512f.cpp) are compiled with
# -mavx2 / -mavx512f. Any inline function or template they emit as a weak (COMDAT) symbol that
# other objects also use could be picked by the linker for the whole program and crash a CPU
# without that ISA. Checks that every weak symbol they define names their own ISA.
# usage: check_isa_symbols.sh OBJECT...   (the tamp_kernels objects; others are ignored)
set -euo pipefail
bad=0
for o in "$@"; do
  case "$o" in
    *simd_avx2.cpp.o) isa=avx2 ;;
    *simd_avx512f.cpp.o) isa=avx512f ;;
    *) continue ;;
  esac
  leaked=$(nm -C --defined-only "$o" | awk '$2 == "W" || $2 == "u"' | grep -v -- "$isa" || true)
  if [ -n "$leaked" ]; then
    echo "$o: weak symbols compiled for $isa but not specific to it:"; echo "$leaked"; bad=1
  fi
done
exit $bad
